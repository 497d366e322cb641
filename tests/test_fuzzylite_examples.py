"""fuzzylite's own example suite (the `examples/` folder of the installed pyfuzzylite):
every FLL engine imported by us and evaluated on the rows of the FLD file beside it, which
holds fuzzylite's outputs (issue 19).

The set and table below record today's state, engine by engine: the engines that match on every
row must keep matching (|error| <= 1e-6 of the output's range, NaN where fuzzylite gives
NaN); the others must fail as recorded, so that an engine which starts to import or to
match is noticed and moved. docs/formats.md (6.5) lists each with its reason, and
`bench/fuzzylite_suite.py` prints the same counts.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from peer_support import PEER_ABSENT_REASON, peer_python, requires_peer

import fuzzydsl
from fuzzydsl.diagnostics import FuzzyDslError
from fuzzydsl.formats import FormatError, import_model, read_engine

TOLERANCE = 1e-6  # of the output's range

MATCH = frozenset({
    "mamdani/matlab/mam21.fll", "mamdani/matlab/mam22.fll", "mamdani/matlab/shower.fll",
    "mamdani/matlab/tank.fll", "mamdani/matlab/tank2.fll", "mamdani/matlab/tipper.fll",
    "mamdani/matlab/tipper1.fll", "mamdani/obstacle_avoidance.fll",
    "mamdani/octave/mamdani_tip_calculator.fll", "takagi_sugeno/matlab/fpeaks.fll",
    "takagi_sugeno/matlab/invkine1.fll", "takagi_sugeno/matlab/invkine2.fll",
    "takagi_sugeno/matlab/membrn1.fll", "takagi_sugeno/matlab/membrn2.fll",
    "takagi_sugeno/matlab/slbb.fll", "takagi_sugeno/matlab/slcp.fll",
    "takagi_sugeno/matlab/sugeno1.fll", "takagi_sugeno/matlab/tanksg.fll",
    "takagi_sugeno/matlab/tippersg.fll", "takagi_sugeno/obstacle_avoidance.fll",
    "takagi_sugeno/octave/cubic_approximator.fll",
    "takagi_sugeno/octave/heart_disease_risk.fll",
    "takagi_sugeno/octave/linear_tip_calculator.fll",
    # `default: nan`, imported as `default nan`: NaN in the rows where no rule fires
    "mamdani/simple_dimmer.fll", "takagi_sugeno/simple_dimmer.fll", "terms/bell.fll",
    "terms/binary.fll", "terms/concave.fll", "terms/constant.fll", "terms/cosine.fll",
    "terms/gaussian.fll", "terms/gaussian_product.fll", "terms/linear.fll",
    "terms/pi_shape.fll", "terms/ramp.fll", "terms/rectangle.fll", "terms/sigmoid.fll",
    "terms/sigmoid_difference.fll", "terms/sigmoid_product.fll", "terms/spike.fll",
    "terms/trapezoid.fll", "terms/triangle.fll", "terms/zs_shape.fll",
})
REFUSED = {  # engine: what the import's reason says
    "hybrid/obstacle_avoidance.fll": "is sugeno while another is mamdani",
    "hybrid/tipper.fll": "is sugeno while another is mamdani",
    "mamdani/all_terms.fll": "FLL term kind 'Discrete'",
    "mamdani/laundry.fll": "FLL term kind 'Discrete'",
    "mamdani/simple_dimmer_chained.fll": "'Power' is not an input variable",
    "mamdani/simple_dimmer_inverse.fll": "'Power' is not an input variable",
    "takagi_sugeno/matlab/juggler.fll": "finite range with lower < upper",
    "takagi_sugeno/matlab/slcp1.fll": "input variable 'in1' has no terms",
    "takagi_sugeno/matlab/slcpp1.fll": "input variable 'in1' has no terms",
    "takagi_sugeno/matlab/sltbu_fl.fll": "input variable 'control1' has no terms",
    "mamdani/octave/investment_portfolio.fll": "hedge 'extremely'",
    "takagi_sugeno/octave/sugeno_tip_calculator.fll": "hedge 'extremely'",
    "takagi_sugeno/approximation.fll": "lock-previous",
    "terms/arc.fll": "FLL term kind 'Arc'",
    "terms/discrete.fll": "FLL term kind 'Discrete'",
    "terms/function.fll": "FLL term kind 'Function'",
    "terms/semi_ellipse.fll": "FLL term kind 'SemiEllipse'",
    "tsukamoto/tsukamoto.fll": "(Tsukamoto is not read)",
}


def _examples() -> Path | None:
    python = peer_python()
    if python is None:
        return None
    out = subprocess.run([str(python), "-I", "-c", "import fuzzylite, os; "
                          "print(os.path.dirname(fuzzylite.__file__))"],
                         capture_output=True, text=True, check=True, timeout=120)
    return Path(out.stdout.strip()) / "examples"


EXAMPLES = _examples()
ENGINES = sorted(str(p.relative_to(EXAMPLES)) for p in EXAMPLES.rglob("*.fll")) if EXAMPLES else []


def test_every_engine_is_recorded() -> None:
    if EXAMPLES is None:
        pytest.skip(PEER_ABSENT_REASON)
    assert len(ENGINES) == 61
    assert set(ENGINES) == MATCH | set(REFUSED)
    assert not MATCH & set(REFUSED)


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    lines = [ln.split() for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    return lines[0], np.array([[float(v) for v in row] for row in lines[1:]])


@requires_peer
@pytest.mark.parametrize("name", ENGINES or ["(no peer)"])
def test_engine(name: str, tmp_path: Path) -> None:
    assert EXAMPLES is not None
    fll = EXAMPLES / name
    text = fll.read_text(encoding="utf-8")
    out = tmp_path / "engine.fz"
    try:
        engine = read_engine(text, str(fll), "fll")
        fz = import_model(fll, "fll", text=text, out_path=out)
    except (FormatError, FuzzyDslError) as exc:
        assert name in REFUSED, f"{name} no longer imports: {exc}"
        assert REFUSED[name] in str(exc)
        return
    assert name not in REFUSED, f"{name} imports now: record it as matching"
    ctrl = fuzzydsl.compile(fuzzydsl.load(str(out), text=fz)).controller()
    header, data = _rows(fll.with_suffix(".fld"))
    n_in = len(ctrl.inputs)
    assert len(header) == n_in + len(ctrl.outputs)
    got, want = ctrl.evaluate_array(data[:, :n_in]), data[:, n_in:]
    span = np.array([v.hi - v.lo for v in engine.outputs])
    same = (np.isnan(got) & np.isnan(want)) | (np.abs(got - want) <= TOLERANCE * span)
    bad = np.flatnonzero(~same.all(axis=1))
    assert bad.size == 0, f"{name}: rows {bad[:5].tolist()} differ, e.g. {got[bad[0]]} " \
                          f"for fuzzylite's {want[bad[0]]}"
