import pytest

from insbench import units as u
from insbench.motions import table4_motions  # noqa: F401  (used by the tests)

LAT = 36.0 * u.DEG  # the paper's latitude


@pytest.fixture
def lat():
    return LAT
