"""The example CI check (`examples/ci/`) against a real `gonio serve` with faults on: the
configured rates and then the live table are injected, and no point is lost."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from tests.service.live_service import running_service

CI = Path(__file__).resolve().parents[2] / "examples" / "ci"


def test_the_example_ci_check_passes_with_faults_on(tmp_path: Path) -> None:
    with running_service(tmp_path / "serve", "--rig", str(CI / "rig-faults.yaml")) as live:
        result = subprocess.run(
            [sys.executable, str(CI / "check_scans.py"), "--faults", str(CI / "faults.json"),
             "--scans", "2", "--timeout", "300"],
            env={**os.environ, "GONIO_URL": live.url, "GONIO_API_KEY": live.admin_key},
            capture_output=True, text=True, timeout=400,
        )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    finished = [line for line in lines
                if re.fullmatch(r"scan \d+: completed, 16 points, resumed \d+×", line)]
    assert len(finished) == 2, result.stdout
    injected = json.loads(lines[-1].removeprefix("faults injected: "))
    assert sum(sum(kinds.values()) for kinds in injected.values()) > 0
    assert "PROBLEM" not in result.stderr
