# Default engine: naturally aspirated 3.8 L V6 (GM/Buick 3800-like), sequential port fuel injection.
# Model: Weeks & Moskwa, SAE 950417, mean-torque predictive. Values and sources: docs/model.md (b).
# The paper gives none of its tables numerically: every table here is a credible initialiser, not
# Moskwa's data. The 2-D tables come from the closed forms of docs/model.md through
# scripts/make_default_tables.py (rows: speed_rpm, columns: map_kpa).
#
# Sections follow the paper's simspec.m: ambient (ambspec), engine (engspec), sensors (sensspec),
# ecu (ctrlspec), actuators (actspec), disturbances (distspec); realtime is the HIL target's own.
# A user configuration is an overlay: it states only the keys it changes. `--set key.path=value`
# overrides any value from the command line.

# --- ambient, engine, disturbances: owned by hil/engine (schema in hil/engine/schema.py) ---
ambient:
  pressure_kpa: 101.325            # standard day
  temperature_k: 298.0
  std_pressure_kpa: 101.325        # reference conditions of the throttle and IAC calibrations
  std_temperature_k: 298.0

engine:
  displacement_m3: 3.8e-3          # paper
  cylinders: 6
  inertia_kg_m2: 0.10              # crank, flexplate, damper, part of the converter; tuned (docs/model.md b0)
  gas_constant_j_kg_k: 287.0
  fuel_lhv_j_kg: 44.0e+6           # gasoline lower heating value
  af_stoich: 14.6                  # GM practice
  coolant_temperature_k: 363.15    # warm engine; not a state of this model
  min_map_kpa: 2.0                 # state guards: the kernel reports a pressure outside these
  max_map_kpa: 150.0
  throttle:
    bore_m: 0.066                  # single-bore throttle body
    discharge_coefficient: 0.68    # tuned: choked flow at 20 deg = 0.066 kg/s with the IAC
    extra_leak_area_m2: 0.0        # a leak beyond the plate clearance (already inside TC(0)), e.g. a vacuum leak
    characteristic:                # TC(alpha), butterfly projected area with a 6 mm^2 clearance (docs/model.md b1)
      angle_deg: [0, 2, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 35, 40, 50, 60, 70, 82, 90]
      tc: [0.0026, 0.0081, 0.0148, 0.0186, 0.0227, 0.0318, 0.0421, 0.0535, 0.0728, 0.1107, 0.1553, 0.2063, 0.2634, 0.326, 0.4662, 0.6227, 0.7906, 1.0, 1.0]
    pressure_ratio_influence:      # PRI(Pman/Pamb), isentropic, normalised to choked flow (docs/model.md b2)
      pressure_ratio: [0.0, 0.5283, 0.565, 0.602, 0.640, 0.677, 0.714, 0.751, 0.788, 0.826, 0.863, 0.900, 0.92, 0.94, 0.96, 0.98, 0.99, 1.0]
      pri: [1.0, 1.0, 0.9970, 0.9878, 0.9722, 0.9498, 0.9202, 0.8824, 0.8355, 0.7778, 0.7066, 0.6171, 0.5586, 0.4894, 0.4041, 0.2889, 0.2054, 0.0]
  manifold:
    volume_m3: 3.4e-3              # paper
    temperature_k: 300.0           # constant: warm engine, intake near ambient
  fuel:
    fast_fraction: 0.53            # epsilon, paper
    slow_tau_s: 0.22               # tau_f, paper
    cmd_to_soi_deg: 60.0           # half the V6 injection spacing (engineering choice)
  torque:
    induction_to_power_deg: 360.0  # mid-intake to mid-expansion
    spark_influence:               # SI(sigma - sigma_MBT), docs/model.md b6
      spark_offset_deg: [-60, -50, -40, -30, -20, -10, 0, 10, 20, 30]
      si: [0.15, 0.40, 0.60, 0.775, 0.90, 0.975, 1.0, 0.975, 0.90, 0.775]
    af_influence:                  # AFI: torque at fixed air relative to stoichiometric; 0 = misfire (b5)
      af: [6, 7, 8, 9, 10, 11, 12, 12.5, 13, 14, 14.6, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24]
      afi: [0, 0.30, 0.62, 0.82, 0.92, 0.975, 1.02, 1.04, 1.04, 1.02, 1.0, 0.985, 0.95, 0.905, 0.855, 0.80, 0.74, 0.62, 0.40, 0.12, 0]
    egr_mbt_correction:            # degrees added to sigma_MBT (b7)
      egr_fraction: [0, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30]
      spark_deg: [0, 3, 7, 11, 16, 21, 26]
    fuel_conversion_efficiency:
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [0.2331, 0.2331, 0.252, 0.2615, 0.2709, 0.2835, 0.293, 0.3008, 0.3055, 0.3103, 0.3134, 0.315, 0.315]   # 0 rpm
        - [0.2331, 0.2331, 0.252, 0.2615, 0.2709, 0.2835, 0.293, 0.3008, 0.3055, 0.3103, 0.3134, 0.315, 0.315]   # 500 rpm
        - [0.246, 0.246, 0.266, 0.276, 0.2859, 0.2992, 0.3092, 0.3175, 0.3225, 0.3275, 0.3308, 0.3325, 0.3325]   # 1000 rpm
        - [0.2538, 0.2538, 0.2744, 0.2847, 0.295, 0.3087, 0.319, 0.3276, 0.3327, 0.3379, 0.3413, 0.343, 0.343]   # 1500 rpm
        - [0.259, 0.259, 0.28, 0.2905, 0.301, 0.315, 0.3255, 0.3342, 0.3395, 0.3448, 0.3483, 0.35, 0.35]   # 2000 rpm
        - [0.259, 0.259, 0.28, 0.2905, 0.301, 0.315, 0.3255, 0.3342, 0.3395, 0.3448, 0.3483, 0.35, 0.35]   # 2500 rpm
        - [0.259, 0.259, 0.28, 0.2905, 0.301, 0.315, 0.3255, 0.3342, 0.3395, 0.3448, 0.3483, 0.35, 0.35]   # 3000 rpm
        - [0.259, 0.259, 0.28, 0.2905, 0.301, 0.315, 0.3255, 0.3342, 0.3395, 0.3448, 0.3483, 0.35, 0.35]   # 3500 rpm
        - [0.259, 0.259, 0.28, 0.2905, 0.301, 0.315, 0.3255, 0.3342, 0.3395, 0.3448, 0.3483, 0.35, 0.35]   # 4000 rpm
        - [0.2571, 0.2571, 0.2779, 0.2883, 0.2987, 0.3126, 0.3231, 0.3317, 0.337, 0.3422, 0.3456, 0.3474, 0.3474]   # 4500 rpm
        - [0.2551, 0.2551, 0.2758, 0.2861, 0.2965, 0.3103, 0.3206, 0.3292, 0.3344, 0.3396, 0.343, 0.3448, 0.3448]   # 5000 rpm
        - [0.2532, 0.2532, 0.2737, 0.284, 0.2942, 0.3079, 0.3182, 0.3267, 0.3319, 0.337, 0.3404, 0.3421, 0.3421]   # 5500 rpm
        - [0.2512, 0.2512, 0.2716, 0.2818, 0.292, 0.3055, 0.3157, 0.3242, 0.3293, 0.3344, 0.3378, 0.3395, 0.3395]   # 6000 rpm
        - [0.2486, 0.2486, 0.2688, 0.2789, 0.289, 0.3024, 0.3125, 0.3209, 0.3259, 0.331, 0.3343, 0.336, 0.336]   # 6500 rpm
        - [0.246, 0.246, 0.266, 0.276, 0.2859, 0.2992, 0.3092, 0.3175, 0.3225, 0.3275, 0.3308, 0.3325, 0.3325]   # 7000 rpm
    mbt_spark:
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [28.2, 27.3, 26.4, 25.5, 24.6, 22.8, 21, 19.2, 17.4, 15.6, 13.8, 12, 12]   # 0 rpm
        - [29.8, 28.9, 28, 27.1, 26.2, 24.4, 22.6, 20.8, 19, 17.2, 15.4, 13.6, 13.6]   # 500 rpm
        - [31.4, 30.5, 29.6, 28.7, 27.8, 26, 24.2, 22.4, 20.6, 18.8, 17, 15.2, 15.2]   # 1000 rpm
        - [33, 32.1, 31.2, 30.3, 29.4, 27.6, 25.8, 24, 22.2, 20.4, 18.6, 16.8, 16.8]   # 1500 rpm
        - [34.6, 33.7, 32.8, 31.9, 31, 29.2, 27.4, 25.6, 23.8, 22, 20.2, 18.4, 18.4]   # 2000 rpm
        - [36.2, 35.3, 34.4, 33.5, 32.6, 30.8, 29, 27.2, 25.4, 23.6, 21.8, 20, 20]   # 2500 rpm
        - [37.8, 36.9, 36, 35.1, 34.2, 32.4, 30.6, 28.8, 27, 25.2, 23.4, 21.6, 21.6]   # 3000 rpm
        - [39.4, 38.5, 37.6, 36.7, 35.8, 34, 32.2, 30.4, 28.6, 26.8, 25, 23.2, 23.2]   # 3500 rpm
        - [41, 40.1, 39.2, 38.3, 37.4, 35.6, 33.8, 32, 30.2, 28.4, 26.6, 24.8, 24.8]   # 4000 rpm
        - [42.6, 41.7, 40.8, 39.9, 39, 37.2, 35.4, 33.6, 31.8, 30, 28.2, 26.4, 26.4]   # 4500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 5000 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 5500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 6000 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 6500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 7000 rpm
    friction_pumping:
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [45.16, 43.64, 42.13, 40.62, 39.11, 36.09, 33.06, 30.04, 27.01, 23.99, 20.97, 17.94, 16.43]   # 0 rpm
        - [46.26, 44.75, 43.24, 41.72, 40.21, 37.19, 34.17, 31.15, 28.13, 25.11, 22.1, 19.08, 17.58]   # 500 rpm
        - [47.76, 46.24, 44.73, 43.22, 41.72, 38.7, 35.69, 32.69, 29.69, 26.7, 23.71, 20.74, 19.25]   # 1000 rpm
        - [49.65, 48.14, 46.63, 45.12, 43.62, 40.62, 37.64, 34.67, 31.71, 28.77, 25.85, 22.94, 21.5]   # 1500 rpm
        - [51.93, 50.42, 48.92, 47.42, 45.93, 42.95, 40.01, 37.09, 34.2, 31.34, 28.51, 25.72, 24.35]   # 2000 rpm
        - [54.61, 53.1, 51.6, 50.11, 48.63, 45.7, 42.8, 39.95, 37.15, 34.4, 31.71, 29.08, 27.79]   # 2500 rpm
        - [57.68, 56.18, 54.69, 53.21, 51.74, 48.85, 46.03, 43.26, 40.58, 37.97, 35.45, 33.02, 31.85]   # 3000 rpm
        - [61.14, 59.64, 58.16, 56.7, 55.25, 52.42, 49.68, 47.03, 44.48, 42.05, 39.74, 37.56, 36.52]   # 3500 rpm
        - [65, 63.51, 62.04, 60.59, 59.17, 56.4, 53.75, 51.22, 48.84, 46.6, 44.52, 42.62, 41.73]   # 4000 rpm
        - [69.25, 67.76, 66.3, 64.87, 63.48, 60.78, 58.22, 55.83, 53.61, 51.57, 49.74, 48.12, 47.39]   # 4500 rpm
        - [73.89, 72.41, 70.96, 69.55, 68.17, 65.53, 63.07, 60.79, 58.72, 56.87, 55.25, 53.88, 53.3]   # 5000 rpm
        - [78.93, 77.45, 76.01, 74.61, 73.25, 70.67, 68.27, 66.09, 64.15, 62.44, 61, 59.85, 59.38]   # 5500 rpm
        - [84.36, 82.89, 81.45, 80.06, 78.72, 76.18, 73.86, 71.77, 69.93, 68.37, 67.09, 66.12, 65.76]   # 6000 rpm
        - [90.18, 88.71, 87.29, 85.91, 84.58, 82.08, 79.82, 77.81, 76.07, 74.62, 73.49, 72.68, 72.41]   # 6500 rpm
        - [96.39, 94.93, 93.51, 92.14, 90.83, 88.36, 86.15, 84.2, 82.54, 81.19, 80.17, 79.5, 79.3]   # 7000 rpm
  volumetric_efficiency:
    speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
    map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
    values:
      - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 0 rpm
      - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 500 rpm
      - [0.2956, 0.4523, 0.5382, 0.5933, 0.632, 0.6834, 0.7164, 0.7395, 0.7568, 0.7703, 0.7811, 0.79, 0.7939]   # 1000 rpm
      - [0.3143, 0.481, 0.5723, 0.6308, 0.672, 0.7266, 0.7617, 0.7863, 0.8047, 0.819, 0.8305, 0.84, 0.8441]   # 1500 rpm
      - [0.3255, 0.4982, 0.5927, 0.6534, 0.696, 0.7526, 0.7889, 0.8144, 0.8335, 0.8483, 0.8602, 0.87, 0.8743]   # 2000 rpm
      - [0.3312, 0.5067, 0.6029, 0.6646, 0.708, 0.7656, 0.8025, 0.8285, 0.8478, 0.8629, 0.875, 0.885, 0.8894]   # 2500 rpm
      - [0.3349, 0.5125, 0.6097, 0.6721, 0.716, 0.7742, 0.8116, 0.8378, 0.8574, 0.8727, 0.8849, 0.895, 0.8994]   # 3000 rpm
      - [0.3368, 0.5153, 0.6132, 0.6759, 0.72, 0.7785, 0.8161, 0.8425, 0.8622, 0.8775, 0.8899, 0.9, 0.9044]   # 3500 rpm
      - [0.3349, 0.5125, 0.6097, 0.6721, 0.716, 0.7742, 0.8116, 0.8378, 0.8574, 0.8727, 0.8849, 0.895, 0.8994]   # 4000 rpm
      - [0.3293, 0.5039, 0.5995, 0.6609, 0.704, 0.7612, 0.798, 0.8238, 0.843, 0.858, 0.8701, 0.88, 0.8843]   # 4500 rpm
      - [0.3181, 0.4867, 0.5791, 0.6384, 0.68, 0.7353, 0.7708, 0.7957, 0.8143, 0.8288, 0.8404, 0.85, 0.8542]   # 5000 rpm
      - [0.3031, 0.4638, 0.5518, 0.6083, 0.648, 0.7007, 0.7345, 0.7582, 0.776, 0.7898, 0.8009, 0.81, 0.814]   # 5500 rpm
      - [0.2881, 0.4409, 0.5246, 0.5783, 0.616, 0.6661, 0.6982, 0.7208, 0.7377, 0.7508, 0.7613, 0.77, 0.7738]   # 6000 rpm
      - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 6500 rpm
      - [0.2582, 0.3951, 0.4701, 0.5182, 0.552, 0.5969, 0.6257, 0.6459, 0.661, 0.6728, 0.6822, 0.69, 0.6934]   # 7000 rpm
  exhaust:
    back_pressure_kpa_s2_kg2: 700.0  # k_exh: Pexh = Pamb + k*mdot^2*(Texh/900), ~25 kPa at rated flow
    back_pressure_ref_temp_k: 900.0
    ego_event_delay_deg: 540.0     # A/F reaches the EGO site 540 crank deg + a transport time later
    ego_transport_delay_s: 0.02
    temperature:
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [530.1, 545.1, 560.1, 575.1, 590.1, 620.1, 650.1, 680.1, 710.1, 740.1, 770.1, 800.1, 815.1]   # 0 rpm
        - [560, 575, 590, 605, 620, 650, 680, 710, 740, 770, 800, 830, 845]   # 500 rpm
        - [590, 605, 620, 635, 650, 680, 710, 740, 770, 800, 830, 860, 875]   # 1000 rpm
        - [620, 635, 650, 665, 680, 710, 740, 770, 800, 830, 860, 890, 905]   # 1500 rpm
        - [650, 665, 680, 695, 710, 740, 770, 800, 830, 860, 890, 920, 935]   # 2000 rpm
        - [680, 695, 710, 725, 740, 770, 800, 830, 860, 890, 920, 950, 965]   # 2500 rpm
        - [710, 725, 740, 755, 770, 800, 830, 860, 890, 920, 950, 980, 995]   # 3000 rpm
        - [740, 755, 770, 785, 800, 830, 860, 890, 920, 950, 980, 1010, 1025]   # 3500 rpm
        - [770, 785, 800, 815, 830, 860, 890, 920, 950, 980, 1010, 1040, 1055]   # 4000 rpm
        - [800, 815, 830, 845, 860, 890, 920, 950, 980, 1010, 1040, 1070, 1085]   # 4500 rpm
        - [830, 845, 860, 875, 890, 920, 950, 980, 1010, 1040, 1070, 1100, 1115]   # 5000 rpm
        - [860, 875, 890, 905, 920, 950, 980, 1010, 1040, 1070, 1100, 1130, 1145]   # 5500 rpm
        - [890, 905, 920, 935, 950, 980, 1010, 1040, 1070, 1100, 1130, 1160, 1175]   # 6000 rpm
        - [920, 935, 950, 965, 980, 1010, 1040, 1070, 1100, 1130, 1160, 1190, 1205]   # 6500 rpm
        - [950, 965, 980, 995, 1010, 1040, 1070, 1100, 1130, 1160, 1190, 1220, 1235]   # 7000 rpm
  # Euler step of offline and lockstep runs (hil sim, hil test, sweeps; hil sim --dt overrides it).
  # A real-time run steps once per tick instead, realtime.period_s (1 + missed steps catching up).
  step_s: 0.0005

# --- actuators: owned by hil/io (schema in hil/io/actuator_schema.py) ---
actuators:
  injector:
    fuel_per_pulse:                # fuel mass per injection vs pulse width; 1 ms dead time, ballistic to 2 ms (b10)
      pulse_width_ms: [0, 1.0, 1.5, 2, 5, 10, 20, 40]
      fuel_mg: [0, 0, 1.105, 2.6, 10.4, 23.4, 49.4, 101.4]
    min_pulse_width_ms: 0.0        # command limits: outside is clamped and counted
    max_pulse_width_ms: 40.0
    soi_to_ivc_min_deg: 0.0
    soi_to_ivc_max_deg: 720.0
  iac:
    full_travel_counts: 160        # GM-style stepper: IacValveCmd 100 % = 160 counts
    flow:                          # choked flow at std conditions vs position (b10)
      position_counts: [0, 10, 20, 40, 60, 80, 100, 120, 140, 160]
      flow_g_s: [0, 0.64, 1.6, 3.68, 5.76, 7.84, 9.92, 12.0, 14.0, 16.0]
  egr:
    orifice_cda_mm2: [12.0, 24.0, 48.0]  # three-solenoid digital valve: EgrValveCmd % selects the binary code
  ignition:
    min_advance_deg: -10.0         # command limits: outside is clamped and counted
    max_advance_deg: 50.0
  open_loop:                       # actuator positions when no ECU drives them (plant-only runs)
    iac_pct: 32.5                  # 52 counts, the paper's test position: 2500 rpm free speed at 5 deg
    egr_pct: 0.0
    soi_to_ivc_deg: 312.0          # paper
    target_af: 14.6                # ideal feed-forward fuelling: true port air / target_af
    spark: mbt                     # "mbt" = sigma_MBT(N, Pman) + EGR correction from the true state

disturbances:
  injector_flow_scale: 1.0         # plant-side injector error: 1.10 = injectors flow 10 % more than the ECU believes
  maf_gain_scale: 1.0              # sensor-side gain error of the air-mass meter
  vacuum_leak_area_m2: 0.0         # unmetered air into the manifold (adds to engine.throttle.extra_leak_area_m2)

# --- sensors: owned by hil/io (schema in hil/io/schema.py) ---
sensors:                           # docs/model.md F (the paper's sensspec.m); raw counts travel on CAN
  adc:
    vref_v: 5.0                    # q = vref / (2^bits - 1)
    noise: true                    # dither n ~ U(-q/2, q/2) before quantisation (the paper's +-1/2 LSB)
  map:                             # V = 0.25 + 4.5 (P - 10)/95: 10-105 kPa in 0.25-4.75 V; 1 LSB = 0.414 kPa
    tau_s: 0.002
    p_lo_kpa: 10.0
    p_hi_kpa: 105.0
    v_lo_v: 0.25
    v_hi_v: 4.75
    adc_bits: 8
  baro:                            # same ADC and transfer as the MAP sensor; no lag
    tau_s: 0.0
    p_lo_kpa: 10.0
    p_hi_kpa: 105.0
    v_lo_v: 0.25
    v_hi_v: 4.75
    adc_bits: 8
  maf:                             # hot wire: V = 1 + 4 sqrt(mdot / 0.25 kg/s), AMStau = 5 ms (paper)
    tau_s: 0.005
    v_zero_v: 1.0
    v_span_v: 4.0
    full_scale_kg_s: 0.25
    adc_bits: 8
    linearised_lsb_g_s: 0.01       # MassAirFlow: the quantised voltage converted back to g/s
  tps:                             # V = 0.5 + 4 alpha/90, 10 bits (paper)
    angle_lo_deg: 0.0
    angle_hi_deg: 90.0
    v_lo_v: 0.5
    v_hi_v: 4.5
    adc_bits: 10
  speed:
    mode: exact                    # or firing_average: mean speed over the last firing interval, held
    firing_interval_deg: 120.0     # V6: 720/6
    lsb_rpm: 0.25
  ego:                             # switching zirconia sensor on y[af_exh] (already delayed by the plant)
    mix_tau_s: 0.05                # exhaust mixing
    lean_to_rich_tau_s: 0.05
    rich_to_lean_tau_s: 0.07
    v_lean_v: 0.1                  # V_static = v_lean + (v_rich - v_lean)/(1 + exp(slope (lambda - 1)))
    v_rich_v: 0.9
    slope_per_lambda: 150.0
    adc_bits: 8
    wideband_tau_s: 0.1            # wideband (LSU-type) sensor, when the signal map sends ego_lambda/ego_afr:
                                   #   its own lag after mixing (t63 ~0.1 s with its controller), digital
  temperature:                     # manifold, coolant, ambient: digital, 1 K steps from -40 degC (DBC)
    tau_s: 0.0
    lsb_k: 1.0
    offset_degc: -40.0

# --- ecu: owned by hil/ecu (schema in hil/ecu/schema.py) ---
# The reference ECU's OWN calibration: its beliefs about the engine are copies of the plant's values
# (docs/model.md), kept separate so an ECU can be mis-calibrated against the engine on purpose.
# Defaults reproduce the paper's baseline controller (docs/model.md G): AMS fuelling, spark at MBT, EGR
# off, no transient compensation, no EGO trim; the IAC is held at 52 counts (32.5 %) whenever the
# throttle is open, and the idle-speed PI runs only at closed throttle.
ecu:
  period_s: 0.005                  # controller step (paper deltaT); ECU_Command goes out every step
  fuel_mode: ams                   # ams: MAF/target_af | speed-density: C1*w*eta_v(N,MAP)*MAP/Tman/target_af
  # real time only: timer = a time-triggered task every period_s on the ECU's own clock (sensor
  # values up to one period old); frame = step as HIL_Engine1 arrives, as the lockstep clock does
  # (on the clock 1.5 periods after the last step when it does not come)
  trigger: timer
  engine:
    displacement_m3: 3.8e-3        # the ECU's copy of Veng (speed-density C1)
    cylinders: 6                   # sequential injection: one pulse per cylinder per cycle
    gas_constant_j_kg_k: 287.0
  fuel:
    target_af: 14.6                # AFdes
    min_speed_rpm: 100.0           # below this there is no usable crank signal: no fuel
    rev_limit_rpm: 7000.0          # fuel cut above, resumes below rev_limit - hysteresis
    rev_limit_hysteresis_rpm: 200.0
    volumetric_efficiency:         # eta_v(N, MAP), a copy of the plant's table (docs/model.md b3)
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 0 rpm
        - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 500 rpm
        - [0.2956, 0.4523, 0.5382, 0.5933, 0.632, 0.6834, 0.7164, 0.7395, 0.7568, 0.7703, 0.7811, 0.79, 0.7939]   # 1000 rpm
        - [0.3143, 0.481, 0.5723, 0.6308, 0.672, 0.7266, 0.7617, 0.7863, 0.8047, 0.819, 0.8305, 0.84, 0.8441]   # 1500 rpm
        - [0.3255, 0.4982, 0.5927, 0.6534, 0.696, 0.7526, 0.7889, 0.8144, 0.8335, 0.8483, 0.8602, 0.87, 0.8743]   # 2000 rpm
        - [0.3312, 0.5067, 0.6029, 0.6646, 0.708, 0.7656, 0.8025, 0.8285, 0.8478, 0.8629, 0.875, 0.885, 0.8894]   # 2500 rpm
        - [0.3349, 0.5125, 0.6097, 0.6721, 0.716, 0.7742, 0.8116, 0.8378, 0.8574, 0.8727, 0.8849, 0.895, 0.8994]   # 3000 rpm
        - [0.3368, 0.5153, 0.6132, 0.6759, 0.72, 0.7785, 0.8161, 0.8425, 0.8622, 0.8775, 0.8899, 0.9, 0.9044]   # 3500 rpm
        - [0.3349, 0.5125, 0.6097, 0.6721, 0.716, 0.7742, 0.8116, 0.8378, 0.8574, 0.8727, 0.8849, 0.895, 0.8994]   # 4000 rpm
        - [0.3293, 0.5039, 0.5995, 0.6609, 0.704, 0.7612, 0.798, 0.8238, 0.843, 0.858, 0.8701, 0.88, 0.8843]   # 4500 rpm
        - [0.3181, 0.4867, 0.5791, 0.6384, 0.68, 0.7353, 0.7708, 0.7957, 0.8143, 0.8288, 0.8404, 0.85, 0.8542]   # 5000 rpm
        - [0.3031, 0.4638, 0.5518, 0.6083, 0.648, 0.7007, 0.7345, 0.7582, 0.776, 0.7898, 0.8009, 0.81, 0.814]   # 5500 rpm
        - [0.2881, 0.4409, 0.5246, 0.5783, 0.616, 0.6661, 0.6982, 0.7208, 0.7377, 0.7508, 0.7613, 0.77, 0.7738]   # 6000 rpm
        - [0.2732, 0.418, 0.4973, 0.5482, 0.584, 0.6315, 0.6619, 0.6834, 0.6993, 0.7118, 0.7218, 0.73, 0.7336]   # 6500 rpm
        - [0.2582, 0.3951, 0.4701, 0.5182, 0.552, 0.5969, 0.6257, 0.6459, 0.661, 0.6728, 0.6822, 0.69, 0.6934]   # 7000 rpm
    transient:                     # inverse wall-wetting (docs/model.md C, Eqs. 2-6) with the ECU's estimates
      enabled: false               # paper baseline: no acceleration enrichment
      fast_fraction: 0.53          # eps estimate
      slow_tau_s: 0.22             # tau_f estimate
  injector:
    model: linear                  # linear: PW = fuel/flow_g_s + dead_time_ms | table: inverse of fuel_per_pulse
    flow_g_s: 2.6                  # static flow q_inj (docs/model.md b0)
    dead_time_ms: 1.0              # PW0; pulse width = fuel/q_inj + dead time
    max_pulse_width_ms: 40.0
    max_duty: 0.95                 # of the 720 deg cycle: PW <= 0.95 * 4 pi / w
    soi_to_ivc_deg: 312.0          # paper
    fuel_per_pulse:                # the ECU's copy of the injector table (docs/model.md b10), for model: table
      pulse_width_ms: [0, 1.0, 1.5, 2, 5, 10, 20, 40]
      fuel_mg: [0, 0, 1.105, 2.6, 10.4, 23.4, 49.4, 101.4]
  spark:
    mbt_spark:                     # sigma_MBT(N, MAP), deg BTDC, a copy of the plant's table (docs/model.md b4)
      speed_rpm: [0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500, 7000]
      map_kpa: [10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 105]
      values:
        - [28.2, 27.3, 26.4, 25.5, 24.6, 22.8, 21, 19.2, 17.4, 15.6, 13.8, 12, 12]   # 0 rpm
        - [29.8, 28.9, 28, 27.1, 26.2, 24.4, 22.6, 20.8, 19, 17.2, 15.4, 13.6, 13.6]   # 500 rpm
        - [31.4, 30.5, 29.6, 28.7, 27.8, 26, 24.2, 22.4, 20.6, 18.8, 17, 15.2, 15.2]   # 1000 rpm
        - [33, 32.1, 31.2, 30.3, 29.4, 27.6, 25.8, 24, 22.2, 20.4, 18.6, 16.8, 16.8]   # 1500 rpm
        - [34.6, 33.7, 32.8, 31.9, 31, 29.2, 27.4, 25.6, 23.8, 22, 20.2, 18.4, 18.4]   # 2000 rpm
        - [36.2, 35.3, 34.4, 33.5, 32.6, 30.8, 29, 27.2, 25.4, 23.6, 21.8, 20, 20]   # 2500 rpm
        - [37.8, 36.9, 36, 35.1, 34.2, 32.4, 30.6, 28.8, 27, 25.2, 23.4, 21.6, 21.6]   # 3000 rpm
        - [39.4, 38.5, 37.6, 36.7, 35.8, 34, 32.2, 30.4, 28.6, 26.8, 25, 23.2, 23.2]   # 3500 rpm
        - [41, 40.1, 39.2, 38.3, 37.4, 35.6, 33.8, 32, 30.2, 28.4, 26.6, 24.8, 24.8]   # 4000 rpm
        - [42.6, 41.7, 40.8, 39.9, 39, 37.2, 35.4, 33.6, 31.8, 30, 28.2, 26.4, 26.4]   # 4500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 5000 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 5500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 6000 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 6500 rpm
        - [44.2, 43.3, 42.4, 41.5, 40.6, 38.8, 37, 35.2, 33.4, 31.6, 29.8, 28, 28]   # 7000 rpm
    egr_correction:                # advance added per EGR valve command (engineering choice, ~b7 at part load)
      egr_pct: [0, 25, 50, 100]
      spark_deg: [0, 5, 10, 16]
    min_advance_deg: -10.0
    max_advance_deg: 50.0
  egr:
    schedule:                      # EGR valve command %, all zero = EGR off (paper baseline)
      speed_rpm: [0, 7000]
      map_kpa: [10, 105]
      values:
        - [0, 0]
        - [0, 0]
  ego:                             # closed-loop trim: PI on the switching EGO around a fuel multiplier
    enabled: false                 # paper baseline: open loop
    switch_voltage_v: 0.5          # below = lean -> add fuel; 0.5 V is lambda = 1 on the sensor curve (docs/model.md F)
    proportional: 0.02             # jump of the multiplier at each rich/lean switch (a clear limit cycle)
    integral_per_s: 0.04           # ramp while lean/rich (4 %/s): a 10 % injector error is trimmed in ~2.5 s
    integral_limit: 0.25           # |multiplier - 1| <= 0.25
    min_coolant_degc: 70.0         # enable conditions: warm engine,
    min_speed_rpm: 500.0           #   running,
    enable_delay_s: 1.0            #   settled after start,
    max_throttle_rate_deg_s: 20.0  #   no throttle transient (rate of the filtered TPS) ...
    throttle_filter_s: 0.05        #   (TPS low-pass for that rate: 10-bit noise alone is 22 deg/s raw)
    transient_hold_s: 0.5          #   ... for this long (the integrator is frozen meanwhile)
    stoich_afr: 14.6               # the ECU's belief of engine.af_stoich: a wideband AFR signal -> lambda
    wideband_kp: 0.2               # wideband sensor (signal map ego_lambda/ego_afr): PI on AFR/target_af - 1,
    wideband_ki_per_s: 1.0         #   checked in lockstep (tests/runner/test_wideband.py)
  idle:                            # idle-speed PI on rpm through the IAC, active at closed throttle
    enabled: true
    target_rpm: 700.0
    throttle_threshold_deg: 1.0    # active when TPS < this
    feed_forward_pct: 16.9         # 27 counts: warm no-load idle at 700 rpm (docs/model.md c)
    kp_pct_per_rpm: 0.04           # reasoned, then checked in lockstep with the plant (hil/ecu/controller.py)
    ki_pct_per_rpm_s: 0.06         # PI zero at 1.5 rad/s
    integral_band_rpm: 300.0       # integrate only within target +- this (no wind-down on a run-down)
    max_close_rate_pct_s: 10.0     # dashpot: the IAC opens at once, closes at most this fast
    min_pct: 0.0
    max_pct: 100.0
    hold_pct: 32.5                 # TPS open: the paper's 52 counts
  inputs:                          # input conditioning: plausible ranges; outside = fault, value clamped
    timeout_s: 0.05                # a sensor frame older than this is stale (10 HIL_Engine1 periods)
    speed_rpm: [0.0, 8000.0]
    map_kpa: [10.0, 105.0]         # the MAP sensor's transfer range (0.25-4.75 V)
    maf_g_s: [0.0, 250.0]
    throttle_deg: [-5.0, 95.0]
    ego_v: [0.0, 1.2]
    ego_lambda: [0.5, 16.0]        # wideband: rich limit to free air (a fuel cut reads lean, not faulty)
    manifold_temp_degc: [-40.0, 150.0]
    coolant_temp_degc: [-40.0, 150.0]
    default_manifold_temp_degc: 27.0   # used for speed-density while ManifoldTemp is faulty or stale
  # on-board diagnosis (docs/faults.md "Diagnosis"): range checks on every input, MAF against
  # speed-density, lost HIL frames; debounced DTCs on ECU_Diag; substitutes and limp home. Every
  # key of hil.ecu.diagnosis_cal.DiagnosisCalibration may be set here (limits, MAP model table)
  diagnosis:
    enabled: true
    debounce_s: 0.1                # a condition must hold this long to set its code
    heal_s: 1.0                    # ... and be absent this long to heal it
    plausibility_debounce_s: 1.0   # P0101 (MAF vs speed-density)
    frame_timeout_s: 0.05          # U1100/U1101: a sensor frame older than this is lost

# --- io: what the target does with the ECU's commands, on either clock (hil/io/policy.py) ---
# these keys were in realtime: before; they are read from there, with a warning, until the next release
io:
  command_timeout_s: 0.015         # no valid ECU command for 3 command periods -> fail-safe
  max_rx_frames_per_tick: 16       # bound on frames drained per tick (the rest wait for the next tick)
  # real time only: no further frame is read in a tick once this much time went into reading
  # (the first always is); 0 = bounded by max_rx_frames_per_tick alone. A frame costs 4-7 us on
  # SocketCAN (docs/realtime.md 0.8), 15-30 us on udp_multicast (measured here)
  rx_budget_s: 2.0e-5
  fail_safe:                       # actuator values applied while no valid ECU command is held
    spark_adv_deg: 10.0
    iac_pct: 32.5
    egr_pct: 0.0
    injectors_off: true

# --- realtime: owned by hil/rt and the target (schema in hil/rt/schema.py) ---
realtime:
  period_s: 0.0005                 # tick period P; releases are absolute, r_k = t0 + k*P
  spin_window_s: 1.0e-4            # W: coarse sleep to r - W, then spin (docs/realtime.md section 4: >= p99 of sleep latency)
  overrun_policy:
    mode: catchup                  # catchup: skip missed ticks' I/O, run the model 1 + missed steps; skip: cyclictest-style
    max_catchup_steps: 4           # more missed releases than this is a real-time violation
    # resync (default): jump the schedule, count the violation and mark the run invalid in the report.
    # On a general-purpose PC host stalls of 2-130 ms happen (docs/realtime.md section 3); stopping would end almost
    # every 10-minute run and leave the ECU without frames. Use stop for acceptance runs (dSPACE/SLRT).
    on_violation: resync
  startup_s: 1.0                   # ticks waking in the first second (wall time) are reported apart, like SLRT's startup duration
  sched_fifo: true                 # each privilege is tried only when enabled; refusals are reported, never fatal
  priority: 80                     # SCHED_FIFO priority (avoid 99: migration/watchdog level)
  cpu: -1                          # pin the loop to this CPU; -1 = no pinning
  mlockall: true                   # mlockall(MCL_CURRENT|MCL_FUTURE)
  cpu_dma_latency: true            # hold /dev/cpu_dma_latency = 0 open during the run
  timer_slack: true                # PR_SET_TIMERSLACK 1 ns (SCHED_OTHER sleeps otherwise overshoot ~50 us)
  record_ticks: 1200000            # per-tick ring: 10 min at 2 kHz (12 int64 fields, 115 MB); older ticks roll off
  histogram_range_us: 2000         # 1 us bins up to this, plus an overflow count
  overflow_ticks_kept: 1000        # tick numbers of histogram overflows kept (bounded list)
  worst_ticks: 10                  # ticks with the largest response time kept with all their phase times
  # false: a tick that sends frames does not read the bus (the command timeout is still checked);
  # what arrived waits one tick (0.5 ms). Reading and sending are the two costly phases on a
  # socket bus, so no tick pays for both (the worst-case TET is what bounds the period).
  rx_on_tx_ticks: false
  # the loop's coarse sleep waits on the bus instead and handles each frame as it arrives (like a
  # CAN receive interrupt); it stops rx_wait_guard_s before the spin window, so a frame read at
  # the last moment is done before the release. The tick then drains only what came after.
  # false: time.sleep, every frame is read by the tick's drain.
  rx_while_waiting: true
  rx_wait_guard_s: 5.0e-5

# --- can: owned by hil/can (schema beside its record in hil/can/settings.py; docs/can.md) ---
can:
  dbc: null                        # DBC file (relative to this file); null = the shipped dbc/hil_engine.dbc
  signal_map: null                 # quantity -> FRAME.SIGNAL (docs/can.md); null = the shipped DBC's built-in map
  rest_bus: false                  # also send every other frame of the HIL's node at its period (start values)
