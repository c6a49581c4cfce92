"""The order the xdist workers are handed the tests in (``conftest.order_by_cost``): the
most expensive work unit first, an xdist group's tests together and in their own order, a
test missing from the measured durations at ``DEFAULT_COST_S``."""

from types import SimpleNamespace

from conftest import DEFAULT_COST_S, order_by_cost


class _Item(SimpleNamespace):
    def get_closest_marker(self, name):
        return None if self.group is None else SimpleNamespace(args=(self.group,))


def test_the_longest_work_goes_first_and_a_group_stays_together():
    items = [_Item(nodeid=n, group=g) for n, g in (
        ("a.py::quick", None), ("b.py::g1", "G"), ("c.py::slow", None), ("b.py::g2", "G"),
        ("d.py::unknown", None))]
    durations = {"a.py::quick": 0.1, "b.py::g1": 20.0, "b.py::g2": 30.0, "c.py::slow": 40.0}
    got = [i.nodeid for i in order_by_cost(items, durations)]
    # G costs 50 s, slow 40 s, the unknown test DEFAULT_COST_S, quick 0.1 s
    assert DEFAULT_COST_S > 0.1
    assert got == ["b.py::g1", "b.py::g2", "c.py::slow", "d.py::unknown", "a.py::quick"]


def test_equal_costs_keep_the_files_order():
    items = [_Item(nodeid=f"t.py::{k}", group=None) for k in "abc"]
    assert [i.nodeid for i in order_by_cost(items, {})] == ["t.py::a", "t.py::b", "t.py::c"]
