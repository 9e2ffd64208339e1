"""One two-subgoal episode the bench tests send to both servers: "the red cube is inside
the red bowl" and "the blue cube is inside the blue bowl" on a 640 x 480 image, with the
whole plan given (no VLM). The red cube is out of its bowl for 10 frames, in it for 30,
hidden for 10 and out again for 20; the blue cube stays out."""

from __future__ import annotations

import bench_repo  # noqa: F401  (puts the repository root on sys.path)

from bench.peer.inside_affordance import inside_program
from t2reward.v1 import reward_pb2 as pb

FRAMES = 70

RED_BOWL = (100.0, 300.0, 200.0, 380.0)
BLUE_BOWL = (400.0, 300.0, 500.0, 380.0)
RED_OUT = (130.0, 100.0, 170.0, 140.0)
RED_IN = (130.0, 320.0, 170.0, 360.0)
BLUE_OUT = (430.0, 100.0, 470.0, 140.0)


def detection(label, box):
    x1, y1, x2, y2 = box
    return pb.Detection(label=label, box=pb.BoundingBox(x1=x1, y1=y1, x2=x2, y2=y2), score=0.9)


def frames() -> list[pb.Frame]:
    """Every frame of the episode, each flagged as a decision."""
    out = []
    for index in range(1, FRAMES + 1):
        detections = [detection("red bowl", RED_BOWL), detection("blue bowl", BLUE_BOWL)]
        red = RED_OUT if index <= 10 or index > 50 else (RED_IN if index <= 40 else None)
        if red is not None:
            detections.append(detection("red cube", red))
        detections.append(detection("blue cube", BLUE_OUT))
        out.append(pb.Frame(index=index, detections=detections, decision=True))
    return out


def open_request(seed: int, motion=pb.UNOBSERVED_MOTION_HOLD) -> pb.OpenEpisodeRequest:
    subgoals = [
        pb.SubgoalSpec(text=f"The {c} cube is inside the {c} bowl.", target=f"{c} cube", references=[f"{c} bowl"])
        for c in ("red", "blue")
    ]
    return pb.OpenEpisodeRequest(
        task="Place the cubes into the matching colored bowls",
        image_size=pb.ImageSize(width=640, height=480),
        initial_detections=list(frames()[0].detections),
        # The numpy peer is Algorithm 1, so the server runs the paper's model too.
        filter=pb.FilterSettings(seed=seed, unobserved_motion=motion, motion=pb.MOTION_MODEL_PAPER),
        plan=pb.PlanOverrides(
            objects=["red cube", "blue cube", "red bowl", "blue bowl"],
            subgoals=subgoals,
            initial_status=[False, False],
            affordances=[inside_program("red bowl"), inside_program("blue bowl")],
        ),
    )
