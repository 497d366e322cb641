"""Every model of the project is already in canonical form (`fuzzydsl fmt --check`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fuzzydsl.review.fmt import format_text

ROOT = Path(__file__).resolve().parent.parent
MODELS = sorted((ROOT / "models").rglob("*.fz"))


def test_models_exist() -> None:
    assert MODELS


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_model_is_canonical(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert format_text(text, str(path)) == text, (
        f"{path.relative_to(ROOT)} is not in canonical form: run "
        f"`fuzzydsl fmt --in-place {path.relative_to(ROOT)}`")
