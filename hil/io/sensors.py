"""The sensor models behind a Python class: configuration, noise, and the values the ECU reads.

:class:`SensorModel` builds the parameter record of :mod:`hil.io.sensor_kernel` from the validated
configuration tree, owns the sensor state and a seeded noise generator, and exposes the three
things the layers above need: ``step`` (the lags), ``sample`` (the ADC: raw CAN values) and
``values`` (what the ECU will decode from those raw values, in engineering units). A runner that
fuses the plant and the sensors in its own ``@njit`` loop uses ``model.state`` and
``model.params`` with :func:`hil.io.sensor_kernel.sensor_step` directly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from hil.errors import ConfigError
from hil.io import sensor_kernel as sk
from hil.io.sensor_kernel import SensorParams

#: ADC channel per ADC sensor signal, and the config section that sets its resolution
#: samples of ADC noise drawn at a time
_NOISE_BLOCK = 256

ADC_SIGNALS: dict[str, tuple[int, str]] = {
    "ManifoldPressure": (sk.A_MAP, "map"),
    "BaroPressure": (sk.A_BARO, "baro"),
    "MafSensorVoltage": (sk.A_MAF, "maf"),
    "ThrottlePosition": (sk.A_TPS, "tps"),
    "EgoVoltage": (sk.A_EGO, "ego"),
}


def _span(section: Mapping[str, Any], name: str, lo: str, hi: str) -> float:
    span = float(section[hi]) - float(section[lo])
    if span <= 0.0:
        raise ConfigError(
            f"sensors.{name}: expected {hi} > {lo}, got {lo}={section[lo]:g}, {hi}={section[hi]:g}"
        )
    return span


def _lsb(vref_v: float, bits: int) -> float:
    return vref_v / float(2**bits - 1)


def build_params(tree: Mapping[str, Any]) -> SensorParams:
    """The kernel parameter record from a validated configuration tree.

    Reads ``sensors``, ``engine.coolant_temperature_k``, ``engine.af_stoich`` and
    ``disturbances.maf_gain_scale``.

    :raises ConfigError: when a transfer function has an empty or reversed range.
    """
    s = tree["sensors"]
    vref = float(s["adc"]["vref_v"])
    m, b, f, t, e = s["map"], s["baro"], s["maf"], s["tps"], s["ego"]
    return SensorParams(
        map_tau_s=m["tau_s"],
        map_p_lo_kpa=m["p_lo_kpa"],
        map_v_lo_v=m["v_lo_v"],
        map_v_per_kpa=_span(m, "map", "v_lo_v", "v_hi_v") / _span(m, "map", "p_lo_kpa", "p_hi_kpa"),
        baro_tau_s=b["tau_s"],
        baro_p_lo_kpa=b["p_lo_kpa"],
        baro_v_lo_v=b["v_lo_v"],
        baro_v_per_kpa=(
            _span(b, "baro", "v_lo_v", "v_hi_v") / _span(b, "baro", "p_lo_kpa", "p_hi_kpa")
        ),
        maf_tau_s=f["tau_s"],
        maf_v_zero_v=f["v_zero_v"],
        maf_v_span_v=f["v_span_v"],
        maf_full_scale_kg_s=f["full_scale_kg_s"],
        maf_gain=float(tree["disturbances"]["maf_gain_scale"]),
        maf_lsb_g_s=f["linearised_lsb_g_s"],
        tps_angle_lo_deg=t["angle_lo_deg"],
        tps_v_lo_v=t["v_lo_v"],
        tps_v_per_deg=(
            _span(t, "tps", "v_lo_v", "v_hi_v") / _span(t, "tps", "angle_lo_deg", "angle_hi_deg")
        ),
        speed_average=1.0 if s["speed"]["mode"] == "firing_average" else 0.0,
        firing_interval_deg=s["speed"]["firing_interval_deg"],
        speed_lsb_rpm=s["speed"]["lsb_rpm"],
        ego_mix_tau_s=e["mix_tau_s"],
        ego_tau_lean_to_rich_s=e["lean_to_rich_tau_s"],
        ego_tau_rich_to_lean_s=e["rich_to_lean_tau_s"],
        ego_v_lean_v=e["v_lean_v"],
        ego_v_rich_v=e["v_rich_v"],
        ego_slope=e["slope_per_lambda"],
        af_stoich=float(tree["engine"]["af_stoich"]),
        temp_tau_s=s["temperature"]["tau_s"],
        temp_lsb_k=s["temperature"]["lsb_k"],
        temp_offset_degc=s["temperature"]["offset_degc"],
        coolant_k=float(tree["engine"]["coolant_temperature_k"]),
        q_map_v=_lsb(vref, m["adc_bits"]),
        q_baro_v=_lsb(vref, b["adc_bits"]),
        q_maf_v=_lsb(vref, f["adc_bits"]),
        q_tps_v=_lsb(vref, t["adc_bits"]),
        q_ego_v=_lsb(vref, e["adc_bits"]),
        max_map=float(2 ** m["adc_bits"] - 1),
        max_baro=float(2 ** b["adc_bits"] - 1),
        max_maf=float(2 ** f["adc_bits"] - 1),
        max_tps=float(2 ** t["adc_bits"] - 1),
        max_ego=float(2 ** e["adc_bits"] - 1),
        ego_wb_on=0.0,
        ego_wb_tau_s=float(e["wideband_tau_s"]),
        ego_wb_gain=1.0,
        ego_wb_lsb=1.0,
        ego_wb_offset=0.0,
        ego_wb_raw_min=0.0,
        ego_wb_raw_max=0.0,
    )


class SensorModel:
    """Every engine sensor between the plant outputs ``y`` and the raw values on CAN.

    :param tree: the validated configuration tree (``Config.tree``).
    :param seed: seed of the ADC noise generator (``numpy.random.default_rng``); the same seed
        gives the same counts. Noise is off when ``sensors.adc.noise`` is false.
    """

    def __init__(self, tree: Mapping[str, Any], seed: int | None = None) -> None:
        #: the kernel parameter record (a NamedTuple of floats)
        self.params: SensorParams = build_params(tree)
        #: the same record as one float64 array, for the cheaper packed kernels
        self.params_array: npt.NDArray[np.float64] = np.array(self.params, dtype=np.float64)
        #: the sensor state, indices S_* of :mod:`hil.io.sensor_kernel`
        self.state: npt.NDArray[np.float64] = np.zeros(sk.N_S)
        #: ADC resolution in bits per ADC signal name (checked against the DBC by the codec)
        self.adc_bits: dict[str, int] = {
            name: int(tree["sensors"][section]["adc_bits"])
            for name, (_, section) in ADC_SIGNALS.items()
        }
        self.vref_v = float(tree["sensors"]["adc"]["vref_v"])
        self.af_stoich = float(tree["engine"]["af_stoich"])
        #: the EGO quantity the frames carry (``meas_<quantity>`` in the log); see configure_ego
        self.ego_quantity = "ego_v"
        self.noise_on = bool(tree["sensors"]["adc"]["noise"])
        self._rng = np.random.default_rng(seed)
        self._noise = np.zeros(sk.N_ADC)
        # noise drawn in blocks: a generator's doubles come in the same order whatever the block
        # size, so the counts are those of one draw per sample, at a fraction of the cost
        self._noise_block = np.zeros((_NOISE_BLOCK, sk.N_ADC))
        self._noise_row = _NOISE_BLOCK
        self._counts = np.zeros(sk.N_C, dtype=np.int64)
        #: the last sample as the ECU decodes it, index M_* of :mod:`hil.io.sensor_kernel`
        self.measured: npt.NDArray[np.float64] = np.full(sk.N_M, np.nan)

    def configure_ego(self, quantity: str, factor: float = 1.0, offset: float = 0.0,
                      raw_range: tuple[int, int] = (0, 0)) -> None:
        """Say which EGO the signal map sends: ``ego_v`` (the narrowband voltage through the ADC,
        the default) or the wideband ``ego_lambda`` / ``ego_afr`` on a signal of ``factor`` and
        ``offset`` (in lambda or AFR) and raw range ``raw_range``. AFR is lambda times
        ``engine.af_stoich``, the model's fuel. Call before :meth:`reset`; the parameters are
        updated in place (a fused loop holding :attr:`params_array` sees them).

        :raises ConfigError: for another quantity or a factor that is not positive and finite.
        """
        if quantity == "ego_v":
            self.params = self.params._replace(ego_wb_on=0.0)
        elif quantity in ("ego_lambda", "ego_afr"):
            if not (np.isfinite(factor) and factor != 0.0 and np.isfinite(offset)):
                raise ConfigError(f"sensors.{quantity}: the wideband signal's factor {factor!r} "
                                  f"and offset {offset!r} must be finite and the factor non-zero")
            self.params = self.params._replace(
                ego_wb_on=1.0, ego_wb_gain=1.0 if quantity == "ego_lambda" else self.af_stoich,
                ego_wb_lsb=float(factor), ego_wb_offset=float(offset),
                ego_wb_raw_min=float(raw_range[0]), ego_wb_raw_max=float(raw_range[1]))
        else:
            raise ConfigError(f"sensors: {quantity!r} is no EGO quantity (ego_v, ego_lambda, "
                              "ego_afr)")
        #: the EGO quantity the frames carry (``meas_<quantity>`` in the log)
        self.ego_quantity = quantity
        self.params_array[:] = np.array(self.params, dtype=np.float64)

    def reset(self, y: npt.NDArray[np.float64]) -> None:
        """Put every lag at the steady value of the plant outputs ``y`` (float64[N_Y])."""
        sk.sensor_reset_packed(self.state, self.params_array, y)
        self._counts[:] = 0
        self.measured[:] = np.nan

    def step(self, y: npt.NDArray[np.float64], dt_s: float) -> None:
        """Advance the sensors by ``dt_s`` seconds with the plant outputs ``y`` of this step."""
        sk.sensor_step_packed(self.state, self.params_array, y, dt_s)

    def sample(
        self, counts_out: npt.NDArray[np.int64], state: npt.NDArray[np.float64] | None = None
    ) -> None:
        """Sample the ADC into ``counts_out`` (int64[N_C]): one raw CAN value per DBC signal.

        ``state`` is the sensor state to sample (default: the current one, :attr:`state`); the
        lockstep clock passes a copy taken earlier in a run of steps for a frame due then.

        The index is C_* of :mod:`hil.io.sensor_kernel`; the signal names are
        ``sensor_kernel.SIGNAL_NAMES``. ADC signals carry the code ``round((v + n)/q)``,
        ``n ~ U(-q/2, q/2)``; the digital ones (speed, temperatures, MassAirFlow) their value
        divided by their LSB. No allocation.
        """
        noise = self._noise
        if self.noise_on:
            if self._noise_row == _NOISE_BLOCK:
                self._rng.random(out=self._noise_block)
                self._noise_block -= 0.5
                self._noise_row = 0
            noise = self._noise_block[self._noise_row]
            self._noise_row += 1
        sk.adc_sample_packed(self.state if state is None else state, self.params_array, noise,
                             counts_out, self.measured)
        self._counts[:] = counts_out

    def values(self) -> dict[str, float]:
        """The last sample in engineering units, as the ECU decodes it, plus the analog EGO voltage.

        Keys: the DBC signal names (kPa, g/s, rpm, deg, V, degC), ``EgoWideband`` (the wideband
        EGO in lambda or AFR, when :meth:`configure_ego` chose one) and ``ego_v`` (the EGO voltage
        before the ADC, for the signal log).
        """
        p, c = self.params, self._counts.tolist()  # python ints: the values are plain floats
        temp = p.temp_offset_degc
        return {
            "ManifoldPressure": p.map_p_lo_kpa + (c[sk.C_MAP] * p.q_map_v - p.map_v_lo_v)
            / p.map_v_per_kpa,
            "BaroPressure": p.baro_p_lo_kpa + (c[sk.C_BARO] * p.q_baro_v - p.baro_v_lo_v)
            / p.baro_v_per_kpa,
            "MafSensorVoltage": c[sk.C_MAF_V] * p.q_maf_v,
            "ThrottlePosition": p.tps_angle_lo_deg + (c[sk.C_TPS] * p.q_tps_v - p.tps_v_lo_v)
            / p.tps_v_per_deg,
            "EgoVoltage": c[sk.C_EGO] * p.q_ego_v,
            "MassAirFlow": c[sk.C_MAF] * p.maf_lsb_g_s,
            "EngineSpeed": c[sk.C_SPEED] * p.speed_lsb_rpm,
            "ManifoldTemp": temp + c[sk.C_TMAN] * p.temp_lsb_k,
            "CoolantTemp": temp + c[sk.C_TCOOL] * p.temp_lsb_k,
            "AmbientTemp": temp + c[sk.C_TAMB] * p.temp_lsb_k,
            "EgoWideband": c[sk.C_EGO_WB] * p.ego_wb_lsb + p.ego_wb_offset,
            "ego_v": float(self.state[sk.S_EGO_V]),
        }

    def measured_into(self, out: npt.NDArray[np.float64], slots: Sequence[int]) -> None:
        """The last sample as the ECU decodes it, without building a dict (the per-tick path):
        ``out[slots[0..4]]`` = ManifoldPressure kPa, MassAirFlow g/s, EngineSpeed rpm,
        ThrottlePosition deg, and the EGO as sent (EgoVoltage V, or the wideband lambda/AFR)."""
        m = self.measured
        for i, slot in enumerate(slots):
            out[slot] = m[i]
