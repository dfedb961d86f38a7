"""`semmap places` configuration: every key with its default and meaning (docs/places.md lists them).

CONFIG is the categorizer's and the view planner's; SIM_CONFIG adds the simulation of `semmap eval
places` (camera, detector). The planner's sensor model (quality_*) is its own belief about detection,
deliberately not the simulator's detector model.
"""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, SHARE, Param, Range
from pipelines.places.curated import CATEGORIES
from pipelines.places.knowledge import KB_NAMES
from pipelines.places.planner import POLICIES

CONFIG: dict[str, Param] = {
    # categorization
    "kb": Param("curated", "object–place knowledge base", KB_NAMES),
    "kb_temperature": Param(
        0.07,
        "softmax temperature of the open-vocabulary similarities (least symmetric KL to the curated table)",
        bounds=POSITIVE,
    ),
    "categories": Param(list(CATEGORIES), "place categories to choose from"),
    "unusual_object_rate": Param(
        0.15,
        "chance an object stands in a room it is not typical of (mixed into each object's λ)",
        bounds=SHARE,
    ),
    "min_score": Param(0.3, "mapped objects with a lower existence score are left out", bounds=SHARE),
    # view planning
    "policy": Param("mdp", "pan policy of plan-views", POLICIES),
    "step_s": Param(0.5, "time between path steps when a poses table is resampled (s)", bounds=POSITIVE),
    "fov_deg": Param(
        58.0,
        "horizontal field of view of the camera (deg; Kinect/Xtion class)",
        bounds=Range(0, 180, lo_open=True),
    ),
    "pan_range_deg": Param(
        300.0, "total pan range, centred on the heading (deg; ±150°)", bounds=Range(0, 360)
    ),
    "pan_speed_deg_s": Param(60.0, "fastest pan rate of the unit (deg/s)", bounds=POSITIVE),
    "pan_bin_deg": Param(10.0, "pan angle discretization of the MDP (deg)", bounds=POSITIVE),
    "horizon": Param(10, "MDP look-ahead (path steps)", bounds=AT_LEAST_ONE),
    "discount": Param(0.9, "MDP discount per step", bounds=SHARE),
    "current_place_only": Param(
        False, "MDP reward from the place the robot is in only (false: every place, by its own gain)"
    ),
    "cell_m": Param(0.25, "floor cell size of the view model (m)", bounds=POSITIVE),
    "min_range_m": Param(0.4, "nearest distance the camera sees objects at (m)", bounds=NON_NEGATIVE),
    "max_range_m": Param(5.0, "farthest distance the view model considers (m)", bounds=POSITIVE),
    "quality_max": Param(0.8, "planner's chance of detecting an object close by and in view", bounds=SHARE),
    "quality_half_m": Param(3.0, "distance where that chance has halved (m)", bounds=POSITIVE),
    "quality_width_m": Param(0.6, "how fast it falls around quality_half_m (m)", bounds=POSITIVE),
    "object_density_m2": Param(0.5, "planner's prior of objects per m² of floor", bounds=NON_NEGATIVE),
}
PRESETS: dict[str, dict] = {"open-vocabulary": {"kb": "open-vocabulary"}}

SIM_CONFIG: dict[str, Param] = {
    **CONFIG,
    "seed": Param(0, "seed of the simulated detector", bounds=NON_NEGATIVE),
    "policies": Param(list(POLICIES), "policies to simulate"),
    "stops": Param(
        True, "keep the trajectory's stands and turns in place (false: drive through without stopping)"
    ),
    "camera_range_m": Param(
        5.0, "simulated depth range: objects farther away are not seen (m)", bounds=POSITIVE
    ),
    "detect_max": Param(0.9, "simulated detector: detection rate of large, near objects", bounds=SHARE),
    "detect_size50_deg": Param(
        5.0, "angular size (deg) at which half of detect_max is reached", bounds=POSITIVE
    ),
    "detect_size_width_deg": Param(
        1.5, "how fast the detection rate rises with angular size (deg)", bounds=POSITIVE
    ),
    "confusion_rate": Param(
        0.15, "share of in-set objects the detector persistently mislabels", bounds=SHARE
    ),
    "ood_other_rate": Param(
        0.7, "share of out-of-set objects labelled `other` (the rest: a wrong label)", bounds=SHARE
    ),
    "position_sigma_m": Param(
        0.1,
        "error of an object's mapped position (m), which can put it in the wrong place",
        bounds=NON_NEGATIVE,
    ),
}
