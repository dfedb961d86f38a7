"""`semmap objects --backend voxels` (Voxeland) configuration: every key with its default, and the
presets (`voxeland`, the method; `majority` and `hard`, the baselines it is measured against).
docs/voxels.md lists the same keys. Lengths in metres; pixel strides at the scan's resolution.
"""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, SHARE, Param, Range
from pipelines.io.frame_config import READ_CONFIG
from pipelines.objects.boxes import boxes_config as shared

VOXEL_SIZE_RANGE_M = (0.02, 0.10)

CONFIG: dict[str, Param] = {
    "backend": Param(shared.BACKEND_VOXELS, shared.CONFIG["backend"].doc, shared.CONFIG["backend"].choices),
    "score_min": Param(0.3, "thing detections with a lower score are not mapped", bounds=SHARE),
    "pose_sigma": shared.CONFIG["pose_sigma"],
    # the sparse voxel map (issue item 1)
    "voxel_size_m": Param(0.05, "voxel edge (m), 0.02 to 0.10", bounds=Range(*VOXEL_SIZE_RANGE_M)),
    "min_depth_m": Param(0.3, "nearest depth used (m)", bounds=NON_NEGATIVE),
    "max_depth_m": Param(5.0, "farthest depth used (m)", bounds=POSITIVE),
    "pixel_stride": Param(
        0,
        "depth pixels used every this many per axis (0: about half a voxel apart at 1.5 m)",
        bounds=NON_NEGATIVE,
    ),
    "free_space": Param(True, "free-space evidence along the rays in front of the measured surface"),
    "free_stride": Param(
        3, "free-space rays: every this many of the used pixels per axis", bounds=AT_LEAST_ONE
    ),
    "free_space_max_m": Param(
        2.0, "free-space evidence up to this far in front of the surface (m)", bounds=NON_NEGATIVE
    ),
    "free_margin_voxels": Param(
        1.5, "no free-space evidence this many voxels in front of the surface", bounds=NON_NEGATIVE
    ),
    "occupancy_min": Param(
        0.5, "voxels hit in a smaller share of the views that saw them are free", bounds=SHARE
    ),
    # mask points (issue item 2)
    "floor_margin_m": Param(
        0.05, "mask points this close above the floor are dropped (bleed onto it, m)", bounds=NON_NEGATIVE
    ),
    "dbscan_eps_voxels": Param(
        1.8, "DBSCAN radius over the mask's voxel centres, in voxels", bounds=POSITIVE
    ),
    "dbscan_min_points": Param(3, "DBSCAN core points need this many neighbours", bounds=AT_LEAST_ONE),
    "min_mask_voxels": Param(
        6, "masks leaving fewer voxels after cleaning are not mapped", bounds=AT_LEAST_ONE
    ),
    # association, merging, pruning
    "cell_voxels": Param(
        2, "association cells are this many voxels per axis (coarse overlap)", bounds=AT_LEAST_ONE
    ),
    "assoc_iou": Param(
        0.3, "a mask joins the instance whose cells it overlaps by at least this IoU…", bounds=SHARE
    ),
    "assoc_inside": Param(0.6, "…or with at least this share of its cells in the instance's…", bounds=SHARE),
    "assoc_class_min": Param(
        0.2, "…when their categories agree this much (Bhattacharyya coefficient)", bounds=SHARE
    ),
    "merge_every": Param(10, "frames between merging passes (and one at the end)", bounds=AT_LEAST_ONE),
    "merge_overlap": Param(
        0.5, "instances sharing this share of the smaller one's cells are merged…", bounds=SHARE
    ),
    "merge_class_min": Param(
        0.2, "…when their categories agree this much (Bhattacharyya coefficient)", bounds=SHARE
    ),
    "min_observations": Param(3, "instances seen in fewer masks are pruned", bounds=AT_LEAST_ONE),
    "trim_quantile": Param(
        0.02, "boxes enclose the instance's voxels within these quantiles (strays)", bounds=Range(0, 0.5)
    ),
    # evidence (issue item 3)
    "instance_evidence": Param(
        "dirichlet",
        "dirichlet: per-voxel Dirichlet over instances and background; hard: a voxel takes the last mask"
        " that covered it (baseline)",
        ("dirichlet", "hard"),
    ),
    "voxel_slots": Param(
        4, "instances a voxel keeps evidence for (the weakest is folded into `rest`)", bounds=AT_LEAST_ONE
    ),
    "mask_evidence": Param(
        1.0, "evidence a mask adds to the voxels it covers, for its instance", bounds=POSITIVE
    ),
    "neighbour_evidence": Param(
        0.3,
        "share of a mask's evidence its voxels' 26 mapped neighbours get (pose noise moves a surface"
        " into the next voxel from view to view)",
        bounds=NON_NEGATIVE,
    ),
    "background_evidence": Param(
        0.5,
        "evidence a view adds to the voxels it saw outside every mask, for `background`",
        bounds=NON_NEGATIVE,
    ),
    "semantic_fusion": Param(
        "dirichlet",
        "dirichlet: α += class scores of each detection; majority: one vote for the detection's top"
        " class (baseline)",
        ("dirichlet", "majority"),
    ),
    "category_prior_mass": Param(
        0.1,
        "Dirichlet prior mass W of the category opinion (u = W / S), spread over the K+1 entries",
        bounds=POSITIVE,
    ),
    "reclassify_min": Param(
        0.05,
        "instances whose semantic uncertainty ((W + evidence for `other`) / S) is this high: reclassify",
        bounds=SHARE,
    ),
    "reobserve_min": Param(
        0.5,
        "instances whose geometric uncertainty (mean voxel vacuity) is this high: re-observe",
        bounds=SHARE,
    ),
    # disambiguation (issue item 4)
    "disambiguate": Param(
        "", "OpenAI-compatible vision chat endpoint (base URL, e.g. http://localhost:11434/v1); '' : none"
    ),
    "vlm_model": Param("", "model name sent to the endpoint"),
    "vlm_crops": Param(
        3, "best crops per uncertain instance sent (largest, most confident masks)", bounds=AT_LEAST_ONE
    ),
    "vlm_repeats": Param(
        3, "questions per instance; each answer naming a candidate is evidence", bounds=AT_LEAST_ONE
    ),
    "vlm_evidence": Param(2.0, "evidence an answer adds to the named category", bounds=POSITIVE),
    "vlm_max_instances": Param(20, "most uncertain instances asked about, at most", bounds=NON_NEGATIVE),
    "vlm_timeout_s": Param(60.0, "seconds to wait for one answer", bounds=POSITIVE),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "voxeland": {},
    "majority": {"semantic_fusion": "majority"},  # baseline: majority-vote semantic fusion
    "hard": {"instance_evidence": "hard"},  # baseline: hard instance assignment per voxel
}
DEFAULT_PRESET = "voxeland"
