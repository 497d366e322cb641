"""Our evaluation against pyfuzzylite's on the same FLL/FIS/FCL file (issue 7).

Exported models: we export a .fz controller, pyfuzzylite evaluates the exported file,
and both must agree to 1e-9 on a grid of inputs. Hand-written files: we import them,
evaluate the imported model, and compare with pyfuzzylite on the original file. Skipped
(with the reason) without the peer environment of .ci/peer-env.sh; FIS and FCL files
also need the fuzzylite 6 CLI that converts them (`--with-cli`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from peer_support import requires_peer, requires_peer_cli, run_peer

import fuzzydsl
from fuzzydsl.formats import export_model, import_model

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "formats"
TOLERANCE = 1e-9


def grid(compiled: fuzzydsl.CompiledController, model: fuzzydsl.LoadedModel, n: int = 41,
         past: float = 0.05) -> dict[str, np.ndarray]:
    """An n x n grid over the inputs' universes, reaching `past` of the width beyond them."""
    ctrl = model.ir.controllers[compiled.plan.name]
    axes = []
    for port in ctrl.inputs:
        var = model.ir.variables[port.var]
        lo, hi = var.lo.value, var.hi.value
        pad = past * (hi - lo)
        axes.append(np.linspace(lo - pad, hi + pad, n))
    mesh = np.meshgrid(*axes, indexing="ij")
    return {p.name: m.ravel() for p, m in zip(ctrl.inputs, mesh, strict=True)}


def ours(path: Path | str, text: str | None = None
         ) -> tuple[fuzzydsl.CompiledController, fuzzydsl.LoadedModel]:
    model = fuzzydsl.load(path, text=text)
    return fuzzydsl.compile(model).controller(), model


def assert_agree(mine: dict[str, np.ndarray], peer: dict[str, np.ndarray]) -> None:
    assert set(mine) == set(peer)
    for name in mine:
        assert np.all(np.isfinite(peer[name])), f"peer NaN for {name}: default not exported"
        error = np.max(np.abs(mine[name] - peer[name]))
        assert error < TOLERANCE, f"{name}: max abs error {error:.3g}"


EXPORTED = [
    ("target", ROOT / "models" / "target_flc.fz"),
    ("mamdani", FIXTURES / "mamdani.fz"),
    ("sugeno1", FIXTURES / "sugeno1.fz"),
]


@requires_peer
@pytest.mark.parametrize(("label", "path"), EXPORTED, ids=[e[0] for e in EXPORTED])
def test_exported_fll_evaluates_as_ours(label: str, path: Path, tmp_path: Path) -> None:
    compiled, model = ours(path)
    fll = tmp_path / f"{label}.fll"
    fll.write_text(export_model(model, "fll"))
    inputs = grid(compiled, model)
    assert_agree(compiled.evaluate(**inputs), run_peer(fll, inputs))


DEFUZZIFIERS = ["centroid", "bisector", "mom", "som", "lom"]
OPERATORS = [("min", "max"), ("product", "sum"), ("min", "probor"), ("product", "max")]


@requires_peer
@pytest.mark.parametrize("defuzzify", DEFUZZIFIERS)
@pytest.mark.parametrize(("implication", "aggregation"), OPERATORS,
                         ids=[f"{i}-{a}" for i, a in OPERATORS])
def test_every_mamdani_combination_as_fuzzylite(defuzzify: str, implication: str,
                                                aggregation: str, tmp_path: Path) -> None:
    text = (FIXTURES / "mamdani.fz").read_text()
    text = (text.replace("implication min", f"implication {implication}")
            .replace("aggregation max", f"aggregation {aggregation}")
            .replace("defuzzify centroid", f"defuzzify {defuzzify}"))
    path = tmp_path / "variant.fz"
    compiled, model = ours(path, text)
    fll = tmp_path / "variant.fll"
    fll.write_text(export_model(model, "fll"))
    inputs = grid(compiled, model, 25)
    assert_agree(compiled.evaluate(**inputs), run_peer(fll, inputs))


HAND_WRITTEN_FLL = ["hand_mamdani.fll", "hand_sugeno.fll"]


@requires_peer
@pytest.mark.parametrize("name", HAND_WRITTEN_FLL)
def test_imported_fll_evaluates_as_fuzzylite(name: str, tmp_path: Path) -> None:
    source = FIXTURES / name
    out = tmp_path / "imported.fz"
    compiled, model = ours(out, import_model(source, out_path=out))
    inputs = grid(compiled, model, 31)
    assert_agree(compiled.evaluate(**inputs), run_peer(source, inputs))


HAND_WRITTEN_CLI = ["hand_sugeno.fis", "hand_mamdani.fis", "hand_mamdani.fcl",
                    "matlab_writefis.fis"]  # the last in the form MATLAB writeFIS writes


@requires_peer_cli
@pytest.mark.parametrize("name", HAND_WRITTEN_CLI)
def test_imported_fis_and_fcl_evaluate_as_fuzzylite(name: str, tmp_path: Path) -> None:
    source = FIXTURES / name
    out = tmp_path / "imported.fz"
    compiled, model = ours(out, import_model(source, out_path=out))
    # FIS and FCL have no lock-range: fuzzylite does not clamp inputs, so stay inside.
    inputs = grid(compiled, model, 31, past=0.0)
    assert_agree(compiled.evaluate(**inputs), run_peer(source, inputs))


@requires_peer_cli
@pytest.mark.parametrize("fmt", ["fis", "fcl"])
def test_exported_fis_and_fcl_read_by_fuzzylite(fmt: str, tmp_path: Path) -> None:
    # FIS/FCL carry no default, so compare where a rule fires (fuzzylite: NaN elsewhere).
    source = FIXTURES / ("sugeno1.fz" if fmt == "fis" else "mamdani_fcl.fz")
    compiled, model = ours(source)
    exported = tmp_path / f"model.{fmt}"
    exported.write_text(export_model(model, fmt))
    inputs = grid(compiled, model, 25, past=0.0)  # no lock-range in FIS/FCL
    mine, peer = compiled.evaluate(**inputs), run_peer(exported, inputs)
    for name in mine:
        fired = np.isfinite(peer[name])
        assert fired.mean() > 0.5
        error = np.max(np.abs(mine[name][fired] - peer[name][fired]))
        assert error < TOLERANCE, f"{name}: max abs error {error:.3g}"


SUGENO_VARIANTS = [("or probor", "or max"), ("or probor", "or sum"),
                   ("and min", "and product"), ("default z", "defuzzify weighted_sum\n  default z")]


@requires_peer
@pytest.mark.parametrize(("old", "new"), SUGENO_VARIANTS, ids=["or-max", "or-sum", "and-product",
                                                              "weighted-sum"])
def test_sugeno_operators_as_fuzzylite(old: str, new: str, tmp_path: Path) -> None:
    text = (FIXTURES / "sugeno1.fz").read_text().replace(old, new)
    compiled, model = ours(tmp_path / "variant.fz", text)
    fll = tmp_path / "variant.fll"
    fll.write_text(export_model(model, "fll"))
    inputs = grid(compiled, model, 25)
    assert_agree(compiled.evaluate(**inputs), run_peer(fll, inputs))
