"""granchan run: the summary marks unresolved sensors and digests many of them."""

import numpy as np

from conftest import invoke

from granchan.cli.run import DIGEST_SENSORS, sensor_rows


def test_a_digest_lists_the_first_every_kth_the_last_and_the_last_reached():
    resolved = np.zeros(500, bool)
    resolved[:37] = True
    rows = sensor_rows(resolved, everything=False)
    assert rows[0] == 0 and rows[-1] == 499 and 36 in rows
    assert len(rows) <= DIGEST_SENSORS + 1
    assert list(sensor_rows(resolved, everything=True)) == list(range(500))
    assert list(sensor_rows(resolved[:12], everything=False)) == list(range(12))


def test_run_summary_marks_sensors_the_wave_has_not_reached(tmp_path):
    config = tmp_path / "chain.toml"
    # 2e-5 s: the wave is still near the striker, far from the chain's last beads
    config.write_text('[geometry]\nkind = "chain"\nbeads = 64\n[sensors]\nbeads = '
                      + str(list(range(1, 65))) + '\n[solver]\ndt = 1e-7\nduration = 2e-5\n'
                      '[output]\nxdmf = false\n')
    out = invoke("run", str(config), "-o", str(tmp_path / "run.h5"))
    assert out.exit_code == 0, out.output
    assert "not resolved" in out.output and "--all-sensors lists all" in out.output
    shown = [line for line in out.output.splitlines() if line.strip().startswith("│")]
    assert len(shown) <= DIGEST_SENSORS + 2
    full = invoke("run", str(config), "-o", str(tmp_path / "run.h5"),
                  "--all-sensors")
    assert full.exit_code == 0
    assert len([line for line in full.output.splitlines()
                if line.strip().startswith("│")]) >= 64
