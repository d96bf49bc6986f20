"""load_dbc: one loader for target, ECU and scripts; errors that name file, frame and signal."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.can.dbc import load_dbc
from hil.errors import DbcError
from hil.resources import default_dbc_path, resource_path

DBC_TEXT = default_dbc_path().read_text()


def broken_dbc(tmp_path: Path, old: str, new: str) -> Path:
    assert old in DBC_TEXT
    path = tmp_path / "broken.dbc"
    path.write_text(DBC_TEXT.replace(old, new))
    return path


def test_the_shipped_dbcs_load() -> None:
    dbc = load_dbc()
    assert [f.name for f in dbc.frames] == ["HIL_Engine1", "HIL_Engine2", "HIL_Status",
                                            "ECU_Command", "ECU_Diag"]
    assert dbc.nodes == ("HIL", "ECU")
    ems = load_dbc(resource_path("dbc/examples/generic_ems.dbc"))
    assert ems.frame("EngSensors1").is_extended
    assert ems.frame("EngSensors2").cycle_time_ms is None


def test_unreadable_dbc(tmp_path: Path) -> None:
    with pytest.raises(DbcError, match=r"missing.dbc: cannot load the DBC: "):
        load_dbc(tmp_path / "missing.dbc")


def test_overlapping_signals(tmp_path: Path) -> None:
    path = broken_dbc(tmp_path, "SG_ MassAirFlow : 24|16@1+", "SG_ MassAirFlow : 20|16@1+")
    with pytest.raises(DbcError) as err:
        load_dbc(path)
    assert str(err.value) == (f"{path}: cannot load the DBC: The signals MassAirFlow and "
                              "ManifoldPressure are overlapping in message HIL_Engine1.")


def test_signal_beyond_its_frame(tmp_path: Path) -> None:
    path = broken_dbc(tmp_path, "SG_ AliveCounter : 48|4@1+", "SG_ AliveCounter : 62|4@1+")
    with pytest.raises(DbcError) as err:
        load_dbc(path)
    assert str(err.value) == (f"{path}: cannot load the DBC: The signal AliveCounter does not "
                              "fit in message ECU_Command.")


def test_signal_too_narrow_for_its_range(tmp_path: Path) -> None:
    path = broken_dbc(tmp_path, '[0|127.5] "%" HIL\n SG_ IacValveCmd',
                      '[0|200] "%" HIL\n SG_ IacValveCmd')
    with pytest.raises(DbcError) as err:
        load_dbc(path)
    assert str(err.value) == (
        f'{path}: signal "EgrValveCmd" of message "ECU_Command" (0x200) is too narrow for its '
        "range [0|200]: 8 unsigned bits with factor 0.5 and offset 0 carry [0|127.5]"
    )


def test_frame_and_signal_lookup_errors() -> None:
    dbc = load_dbc()
    with pytest.raises(DbcError) as err:
        dbc.frame("EMS_1", "sensors.speed_rpm")
    assert str(err.value) == (f'{dbc.path}: no message "EMS_1" (signal map key sensors.speed_rpm);'
                              " the DBC has HIL_Engine1, HIL_Engine2, HIL_Status, ECU_Command,"
                              " ECU_Diag")
    with pytest.raises(DbcError) as err:
        dbc.signal("HIL_Engine2", "Lambda", "sensors.ego_lambda")
    assert str(err.value) == (
        f'{dbc.path}: message "HIL_Engine2" (0x101) has no signal "Lambda" (signal map key '
        "sensors.ego_lambda); it has EgoVoltage, ManifoldTemp, CoolantTemp, AmbientTemp, "
        "BaroPressure, Engine2Counter")


def test_an_unchanged_dbc_is_parsed_once(tmp_path: Path) -> None:
    import os
    import shutil

    from hil.can.dbc import load_dbc
    from hil.resources import default_dbc_path

    path = tmp_path / "copy.dbc"
    shutil.copy(default_dbc_path(), path)
    first = load_dbc(path)
    assert load_dbc(path) is first
    # an edit (new modification time) is parsed again
    text = path.read_text().replace("BO_ 256 HIL_Engine1", "BO_ 288 HIL_Engine1")
    path.write_text(text)
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    second = load_dbc(path)
    assert second is not first and second.by_name["HIL_Engine1"].frame_id == 288
