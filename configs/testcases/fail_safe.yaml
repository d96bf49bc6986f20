# Fail-safe on ECU silence and recovery. Real time only: a lockstep run has no way to silence the
# reference ECU for a window (hil.runner.offline.simulate runs it at every step), so offline
# this case is reported as skipped, not passed. In real time, `hil test --realtime
# --with-reference-ecu` stops the ECU process (SIGSTOP) over ecu_silence and resumes it (SIGCONT);
# the window is in model time (the log's time_s), and the target itself sends both signals.
hil_test: 1
cases:
  - name: fail_safe_on_ecu_silence
    description: >
      The ECU falls silent for 0.5 s: the target must enter fail-safe once the last
      command is realtime.command_timeout_s (15 ms, three command periods) old, hold the
      fail-safe actuators (injectors off, spark 10 deg), and leave fail-safe as soon as valid
      commands come back.
    # free-revving at 5 deg, ~2500 rpm. With the injectors off the friction and pumping torque
    # (~50 N m on 0.10 kg m^2) brings the engine down to ~700 rpm in the 0.5 s, with an empty
    # fuel film: it does not pick up again and stalls after the ECU is back (measured in real
    # time). That is the plant's answer to a fuel cut; this case checks the target's behaviour.
    scenario:
      duration_s: 3.0
      initial: steady
      inputs: {throttle_deg: 5.0, load_torque_nm: 0.0}
    clock: realtime
    ecu_silence: [1.0, 1.5]
    expect:
      # ecu_silent is the SIGSTOP; the ECU's last frame went out up to one period (5 ms) before,
      # so entry is due 10-15 ms after it, plus one 0.5 ms tick. The real-time limit allows the
      # host stalls the deadline report accounts for (on a busy shared host 2-130 ms).
      - {event: fail_safe_entered, within_s: 0.016, of_event: ecu_silent,
         realtime: {within_s: 0.25}}
      # the ECU's next command after SIGCONT is due within one period (5 ms); the target reads it
      # within a tick; the ECU process must first be scheduled again on a loaded host (the
      # target sends SIGSTOP/SIGCONT itself and stamps ecu_silent/ecu_resumed in its model time,
      # the clock of its own events, so neither event can come before its cause)
      - {event: fail_safe_left, within_s: 0.011, of_event: ecu_resumed, realtime: {within_s: 0.5}}
      # the target's fail_safe flag over the silence, once even a late entry (the real-time
      # limit above) has happened, until the ECU resumes
      - {signal: fail_safe, min: 1.0, during: [1.3, 1.45]}
      # the fail-safe outputs (realtime.fail_safe): injectors off, spark 10 deg
      - {signal: mdot_fi_kg_s, max: 0.0, during: [1.3, 1.45]}
      - {signal: spark_adv_deg, within: [9.9, 10.1], during: [1.3, 1.45]}
      # and off again once the ECU is back (0.5 s after the resume: the real-time limit above)
      - {signal: fail_safe, max: 0.0, during: [2.05, 3.0]}
