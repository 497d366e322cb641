"""Run pyfuzzylite, our reference for FLL/FIS/FCL export and import (issue 7), from our tests.

pyfuzzylite 8 needs numpy < 2, so it lives in a second virtual environment built by
`.ci/peer-env.sh`; we call its python on `tests/peer/fll_eval.py` as a subprocess and
exchange JSON files with it.

Environment:
    FUZZYDSL_PEER_PYTHON  the peer interpreter (overrides the venv below)
    FUZZYDSL_PEER_VENV    the peer venv, relative to the repo root unless absolute
                          (default .venv-peer), as in .ci/peer-env.sh
    FUZZYDSL_FUZZYLITE_CLI the fuzzylite 6 CLI converting .fis/.fcl to FLL for the peer
                          (default: `fuzzylite` on PATH, Debian package `fuzzylite`)
    FUZZYDSL_REQUIRE_PEER when "1", a missing peer (or CLI) is an error when this module
                          is imported, instead of a skip (for CI)
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
FLL_EVAL = REPO_ROOT / "tests" / "peer" / "fll_eval.py"
FLL_BATCH = REPO_ROOT / "tests" / "peer" / "fll_batch.py"
PEER_ABSENT_REASON = "pyfuzzylite peer environment absent: run .ci/peer-env.sh"
CLI_ABSENT_REASON = (
    "fuzzylite 6 command-line tool absent (pyfuzzylite reads only FLL; .fis/.fcl are "
    "converted by it): run .ci/peer-env.sh --with-cli"
)
# Generous: one 1e5-sample Mamdani run at centroid resolution 200 takes pyfuzzylite
# about 2 s here, and resolution 1000 (its default) about 19 s.
PEER_TIMEOUT_S = 600.0


class PeerError(RuntimeError):
    """The peer script failed; the message carries its exit code and stderr."""


def peer_python() -> Path | None:
    """The peer environment's python, or None when it is not there."""
    configured = os.environ.get("FUZZYDSL_PEER_PYTHON")
    if configured:
        path = Path(configured)
    else:
        venv = Path(os.environ.get("FUZZYDSL_PEER_VENV", ".venv-peer"))
        if not venv.is_absolute():
            venv = REPO_ROOT / venv
        path = venv / "bin" / "python"
    return path if path.exists() else None


def fuzzylite_cli() -> Path | None:
    """The fuzzylite 6 command-line tool that lets the peer read .fis and .fcl, or None."""
    configured = os.environ.get("FUZZYDSL_FUZZYLITE_CLI")
    found = configured if configured else shutil.which("fuzzylite")
    return Path(found) if found and Path(found).exists() else None


def _decode(value: Any) -> float:
    # fll_eval.py writes NaN as null and infinities as "inf"/"-inf" (JSON has neither).
    if value is None:
        return math.nan
    return float(value)


def _run(arguments: list[str]) -> subprocess.CompletedProcess[str]:
    python = peer_python()
    if python is None:
        raise PeerError(PEER_ABSENT_REASON)
    # -I: ignore PYTHONPATH and user site-packages, which could hand the peer our numpy 2.
    command = [str(python), "-I", str(FLL_EVAL), *arguments]
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=PEER_TIMEOUT_S, check=False
    )
    if result.returncode != 0:
        raise PeerError(f"{' '.join(command)} exited {result.returncode}:\n{result.stderr.strip()}")
    return result


def run_peer(model_path: Path | str, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """pyfuzzylite's outputs, one float array per output variable, for the given input columns."""
    with tempfile.TemporaryDirectory(prefix="fuzzydsl-peer-") as tmp:
        inputs_path = Path(tmp) / "inputs.json"
        out_path = Path(tmp) / "out.json"
        columns = {
            name: [None if math.isnan(v) else v for v in np.asarray(values, dtype=float).tolist()]
            for name, values in inputs.items()
        }
        inputs_path.write_text(json.dumps({"inputs": columns}, allow_nan=False))
        _run([str(Path(model_path).resolve()), str(inputs_path), str(out_path)])
        document = json.loads(out_path.read_text())
    return {
        name: np.array([_decode(v) for v in values], dtype=float)
        for name, values in document["outputs"].items()
    }


def run_peer_batch(jobs: list[tuple[Path, Path]]) -> dict[str, dict[str, np.ndarray] | str]:
    """pyfuzzylite's outputs for many (FLL model, FLD file) pairs in one process: per model
    (its path as given) the output columns on the FLD's inputs, or the peer's error text."""
    python = peer_python()
    if python is None:
        raise PeerError(PEER_ABSENT_REASON)
    with tempfile.TemporaryDirectory(prefix="fuzzydsl-peer-") as tmp:
        jobs_path, out_path = Path(tmp) / "jobs.json", Path(tmp) / "out.json"
        jobs_path.write_text(json.dumps({"jobs": [{"model": str(m), "fld": str(f)}
                                                  for m, f in jobs]}))
        command = [str(python), "-I", str(FLL_BATCH), str(jobs_path), str(out_path)]
        result = subprocess.run(command, capture_output=True, text=True,
                                timeout=PEER_TIMEOUT_S, check=False)
        if result.returncode != 0:
            raise PeerError(f"{' '.join(command)} exited {result.returncode}:\n"
                            f"{result.stderr.strip()}")
        document = json.loads(out_path.read_text())
    out: dict[str, dict[str, np.ndarray] | str] = {}
    for model, got in document["results"].items():
        out[model] = got["error"] if "error" in got else {
            name: np.array([_decode(v) for v in values], dtype=float)
            for name, values in got["outputs"].items()}
    return out


def run_peer_bench(
    model_path: Path | str, n: int, seed: int = 0, repeat: int = 3
) -> dict[str, Any]:
    """pyfuzzylite's best-of-`repeat` vectorised timing of N samples: {"evals_per_s": ...}."""
    model = str(Path(model_path).resolve())
    result = _run(["--bench", str(n), "--seed", str(seed), "--repeat", str(repeat), model])
    document: dict[str, Any] = json.loads(result.stdout)
    return document


def _requirement(present: bool, reason: str) -> pytest.MarkDecorator:
    if present:
        return pytest.mark.skipif(False, reason=reason)
    if os.environ.get("FUZZYDSL_REQUIRE_PEER") == "1":
        # CI sets this so that a broken peer-env step cannot turn into silent skips:
        # the modules that import this one then fail to collect, loudly.
        raise PeerError(f"{reason} (FUZZYDSL_REQUIRE_PEER=1)")
    return pytest.mark.skip(reason=reason)


requires_peer = _requirement(peer_python() is not None, PEER_ABSENT_REASON)
"""Mark a test or class that needs the pyfuzzylite peer; skipped with a reason without it."""

requires_peer_cli = _requirement(
    peer_python() is not None and fuzzylite_cli() is not None,
    PEER_ABSENT_REASON if peer_python() is None else CLI_ABSENT_REASON,
)
"""Mark a test that hands the peer a .fis or .fcl file (needs the fuzzylite 6 CLI too)."""
