"""The Python API of dynabs: GR(1) synthesis, a mission planned end to end, and an executor
stepped by a control loop that integrates the robot's dynamics itself (as a robot would)."""

import math
import pathlib

import pytest

import dynabs

ROOT = pathlib.Path(__file__).resolve().parents[3]
CORPUS = ROOT.parent / "shared" / "corpus" / "slugs"
THREE_REGIONS = ROOT / "examples" / "three-regions"


def test_gr1_verdicts_match_the_corpus():
    realizable = dynabs.gr1(str(CORPUS / "examples" / "fastslow__fastslow_orig.slugsin"))
    assert realizable.realizable
    strategy = realizable.strategy_json()
    assert strategy is not None and '"nodes"' in strategy
    lost = dynabs.gr1(CORPUS / "examples" / "baby_network.slugsin", robotics_init=True)
    assert not lost.realizable
    assert lost.strategy_json() is None


def test_bad_input_is_an_exception_with_the_message(tmp_path):
    spec = tmp_path / "bad.slugsin"
    spec.write_text("[INPUT]\na\n[SYS_TRANS]\n& a\n")
    with pytest.raises(dynabs.BadInputError) as err:
        dynabs.gr1(spec)
    assert "bad.slugsin:4:" in str(err.value)  # the file and the line
    assert issubclass(dynabs.BadInputError, dynabs.DynabsError)
    with pytest.raises(dynabs.BadInputError, match="mission.toml"):
        dynabs.Mission.load(tmp_path / "no-such-mission")


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("three-regions")
    mission = dynabs.Mission.load(THREE_REGIONS)
    assert mission.name == "three-regions"
    return mission.run(out=tmp / "out", cache=tmp / "cache")


def test_the_mission_is_implementable_and_reported(plan):
    assert plan.implementable
    report = plan.report
    assert report["implementable"] is True
    assert report["funnels"] and all(f["verified"] for f in report["funnels"])
    assert (plan.out / "report.json").is_file()


def unicycle_step(pose, v, omega, dt):
    """The robot's own dynamics (RK4 on the kinematic unicycle), not the executor's."""

    def f(p):
        return (v * math.cos(p[2]), v * math.sin(p[2]), omega)

    k1 = f(pose)
    k2 = f([p + dt / 2 * k for p, k in zip(pose, k1)])
    k3 = f([p + dt / 2 * k for p, k in zip(pose, k2)])
    k4 = f([p + dt * k for p, k in zip(pose, k3)])
    return [p + dt / 6 * (a + 2 * b + 2 * c + d) for p, a, b, c, d in zip(pose, k1, k2, k3, k4)]


def test_an_executor_drives_the_robot_through_regions(plan):
    executor = plan.executor()
    pose = list(executor.pose)
    dt = 0.01
    regions = [executor.region]
    commands = 0
    for step in range(int(120 / dt)):
        v, omega = executor.step(tuple(pose), {"person": False}, dt)
        assert math.isfinite(v) and math.isfinite(omega) and abs(omega) <= 1.0 + 1e-9
        commands += 1
        pose = unicycle_step(pose, v, omega, dt)
        if executor.region != regions[-1]:
            regions.append(executor.region)
    assert commands == 12000
    assert len(set(regions)) >= 2, regions


def test_executor_inputs_are_checked(plan):
    with pytest.raises(dynabs.UncoveredError):
        plan.executor(start=(1000.0, 1000.0, 0.0))
    executor = plan.executor()
    with pytest.raises(dynabs.BadInputError, match="no_such_sensor"):
        executor.step(executor.pose, {"no_such_sensor": True}, 0.01)
    with pytest.raises(dynabs.BadInputError, match="dt"):
        executor.step(executor.pose, {}, -1.0)
    # "no person outside r1": a person seen once the robot has completed another region breaks
    # the assumptions, and the executor says so instead of making up a move.
    pose = list(executor.pose)
    with pytest.raises(dynabs.AssumptionViolated):
        for _ in range(int(300 / 0.01)):
            away = executor.transition is not None and executor.transition[1] != "r1"
            v, omega = executor.step(tuple(pose), {"person": away}, 0.01)
            pose = unicycle_step(pose, v, omega, 0.01)


def test_a_funnel_job_runs_from_json():
    import json

    mission = dynabs.Mission.load(THREE_REGIONS)
    context = mission.funnel_context()
    regions = json.loads(context)["map"]
    assert "r1" in regions and "r3" in regions
    # The map's indices: r1 -> r3, inside r1 (the target is added to the invariant).
    job = {"start": {"Region": 0}, "goal": None, "target": 2, "allowed": [0]}
    outcome = json.loads(dynabs.run_funnel_job(context, json.dumps(job)))
    assert set(outcome) <= {"Funnel", "Failure"}
    if "Funnel" in outcome:
        assert outcome["Funnel"]["mc"]["escapes"] == 0
    with pytest.raises(dynabs.BadInputError, match="the job"):
        dynabs.run_funnel_job(context, "{}")
