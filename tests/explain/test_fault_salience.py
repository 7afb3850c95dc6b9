"""A fault explained with a behaviour model: the salient obstacle is a candidate, with its heat."""

from inspectlang.control.controllers import ProportionalController
from inspectlang.interpreter import Limits, run
from inspectlang.language.parser import parse
from inspectlang.library import ControllerSpec, Goal, Library
from tests.explain import scene


def test_the_model_explains_the_last_moments_and_the_barrier_is_blamed(model):
    # The baseline drives east into the barrier; it carries the scene's model, so the fault's
    # last moments are explained by occlusion as well as by distance.
    def with_model(transition, target, library):
        controller = ProportionalController(target)
        controller.model = model
        return controller

    library = Library(goals={"2": Goal("2", 10.0, 3.0, radius=0.8)},
                      controllers={("origin", "2"): ControllerSpec("origin", "2")})
    result = run(parse("execute(2)\n"), library, scene.rig(), controller=with_model,
                 limits=Limits(stuck_after=3.0))
    found = result.fault_explanation
    assert result.fault.reason == "stuck" and found.model == "1-2"
    barrier = found.candidates[0]
    assert barrier.id == "barrier-1" and "salient" in barrier.why and barrier.heat >= 0.8
    # The barrel behind the wall is never salient-and-seen, so it is no candidate.
    assert "barrel-1" not in [c.id for c in found.candidates]
    assert [r.removed for r in found.helped] == ["barrier-1"]
    assert "salience from model 1-2" in found.describe()
