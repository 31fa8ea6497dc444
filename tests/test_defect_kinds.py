"""Custom defect kinds: a plugin registers a kind with its label, colour and verdict rule; clashes are errors."""

import pytest

from mission import hookimpl
from mission.load.mission_file import Mission
from mission.host.pipeline import Pipeline
from mission.host.manager import PluginError, defect_kinds, load_plugins
from mission.types import DefectKindSpec, ExtentRule

KINK = DefectKindSpec("kink", "kink", "#118877", ExtentRule(monitor_severity=0.2, replace_severity=0.6, replace_extent_d=1))


class KinkPlugin:
    def __init__(self, kinds):
        self.kinds = kinds

    @hookimpl
    def ropescout_defect_kinds(self):
        return self.kinds


def mission() -> Mission:
    return Mission.model_validate({"mission": "m", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}]})


def test_a_registered_kind_reaches_the_pipeline():
    pm = load_plugins()
    pm.register(KinkPlugin([KINK]), name="kinks")
    assert defect_kinds(pm) == [KINK]
    assert Pipeline.from_mission(pm, mission()).defect_kinds == (KINK,)


@pytest.mark.parametrize(("kinds", "message"), [
    ([DefectKindSpec("rust", "rust", "#118877", ExtentRule())], "defect kind 'rust' is offered by both plugin 'ropescout'"),
    ([DefectKindSpec("kink", "kink", "red", ExtentRule())], "colour 'red', not #rrggbb"),
    ([DefectKindSpec("kink", "kink", "#118877")], "needs a rule"),
    (["kink"], "not a DefectKindSpec"),
])
def test_a_kind_that_does_not_fit_is_a_plugin_error(kinds, message):
    pm = load_plugins()
    pm.register(KinkPlugin(kinds), name="kinks")
    with pytest.raises(PluginError, match=message):
        defect_kinds(pm)


def test_two_plugins_registering_one_kind_is_an_error():
    pm = load_plugins()
    pm.register(KinkPlugin([KINK]), name="kinks")
    pm.register(KinkPlugin([KINK]), name="more_kinks")
    with pytest.raises(PluginError, match="offered by both plugin 'kinks' and plugin 'more_kinks'"):
        defect_kinds(pm)


def test_the_rule_judges_by_severity_and_extent():
    assert KINK.rule.judge(0.1, 1.0, 10) == "ok"
    assert KINK.rule.judge(0.3, 1.0, 10) == "monitor"
    assert KINK.rule.judge(0.7, 0.005, 10) == "monitor"  # half a diameter: shorter than the rule's 1 d
    assert KINK.rule.judge(0.7, 0.02, 10) == "replace"
    assert "discard at severity 0.6 or more over 1 d" in KINK.describe()
