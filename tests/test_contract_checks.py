"""The plugin contract's checks fail where they should (tensionfield.testing tests what it
claims): a basis whose ``interpolating`` trait is false to what it does is caught either way."""

from __future__ import annotations

import pytest

from tensionfield.testing.contract import DISCRETISATIONS, build_approximant, check_interpolation


class Declared:
    """An approximant with its ``interpolating`` trait replaced (all else delegated)."""

    def __init__(self, approximant, interpolating: bool):
        self._inner, self.interpolating = approximant, interpolating

    def __getattr__(self, name):
        return getattr(self._inner, name)


@pytest.mark.parametrize("layout", list(DISCRETISATIONS))
@pytest.mark.parametrize("name,params,interpolates", [
    ("fem", {"order": 1}, True), ("fem", {"order": 2}, True),
    ("mls", {}, False), ("rkpm", {}, False), ("erkm", {}, False),
])
def test_interpolation_check_catches_a_false_trait(layout, name, params, interpolates):
    approximant = build_approximant(name, DISCRETISATIONS[layout](), params)
    assert approximant.interpolating is interpolates
    check_interpolation(approximant)                       # the true trait passes
    with pytest.raises(AssertionError, match="declares interpolating"):
        check_interpolation(Declared(approximant, not interpolates))
