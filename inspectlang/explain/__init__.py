"""Why the robot moved as it did: occlusion sensitivity, salient objects and counterfactual
scenes (docs/explain.md).

A behaviour model predicts where the robot will be 1 … 5 s ahead from the
100 × 100 crop of the top view centred on it and its velocities. To explain one
prediction:

* **occlusion sensitivity** (:mod:`.occlusion`) — a black patch the robot's size (in
  crop pixels) slides over the crop with a stride of half its size; at every placement
  the Euclidean change of the predicted positions (all horizons together, metres) is
  recorded, spread over the pixels the patch covered (mean over the placements
  covering a pixel) and normalised so the largest change is 1. Occluded crops go
  through the network in batches, one forward pass per batch; a placement over
  nothing but black floor changes nothing, so it gets 0 without a pass. The robot's own
  drawing is never painted over: it is where the robot is, not a cause.
* **salient objects** (:mod:`.objects`) — the obstacles (and inspection areas) in the
  crop whose heat reaches at least ``threshold`` (0.8, the paper's value); of those, the
  explanation keeps the ones the on-board camera sees. By default (``saliency="objects"``)
  an object's heat is how far taking it out of the scene moves the prediction, over the
  most any one object's removal does; ``saliency="pixels"`` reads it off the heat map
  (the paper's rule, normalised over the whole crop, walls included).
* **counterfactuals** (:mod:`.counterfactuals`) — remove, add or move objects on a copy
  of the rig, render the crop again and compare the two predictions horizon by horizon.

``explain`` and ``counterfactual`` take a model, a rig and the robot's state and
return frozen values (:mod:`.explanation`, :mod:`.counterfactuals`); ``load_moment``
reads that state from a demonstration or an interpreter trace; ``explain_moment``
puts the pieces together for the CLI (:mod:`.moment`). The trace itself is read by
:mod:`inspectlang.artefacts.trace`; the camera's field of view and the ground truth of
what lies ahead (``obstacles_ahead``) are the simulator's (:mod:`inspectlang.sim.sensors`).
"""

from __future__ import annotations

from inspectlang.explain.counterfactuals import (
    Add, Counterfactual, Edit, Move, Remove, apply_edits, counterfactual, parse_edit,
)
from inspectlang.explain.explanation import (
    CONTROL_DT, DEFAULT_SALIENCY, DEFAULT_THRESHOLD, DISPLAY_SIZE, SALIENCY_RULES, Explanation,
    by_removal, display_frame, explain, predict, render_crop,
)
from inspectlang.explain.moment import (
    Moment, demo_segments, explain_moment, goal_of, load_model, load_moment,
)
from inspectlang.explain.objects import CropFrame, SceneObject, detect_objects, robot_mask
from inspectlang.explain.occlusion import (
    DEFAULT_BATCH, DEFAULT_RESOLUTION, MIN_CHANGE, HeatMap, model_input, occlusion_heat, robot_patch,
)

__all__ = [
    "Add", "CONTROL_DT", "Counterfactual", "CropFrame", "DEFAULT_BATCH", "DEFAULT_RESOLUTION",
    "DEFAULT_SALIENCY", "DEFAULT_THRESHOLD", "DISPLAY_SIZE", "Edit", "Explanation", "HeatMap",
    "MIN_CHANGE", "Moment", "Move", "Remove", "SALIENCY_RULES", "SceneObject", "apply_edits",
    "by_removal", "counterfactual", "demo_segments", "detect_objects", "display_frame",
    "explain", "explain_moment", "goal_of", "load_model", "load_moment", "model_input",
    "occlusion_heat", "parse_edit", "predict", "render_crop", "robot_mask", "robot_patch",
]
