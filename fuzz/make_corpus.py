"""Writes the seed corpus of the fuzz targets into fuzz/corpus/<target>/.

    .venv/bin/python fuzz/make_corpus.py

affordance_compile: the reference's example programs (crates/affordance/language-reference.md)
and hostile ones. request_validation: protobuf encodings, made with the Python
package's generated messages, of frames (good and each kind of bad), a PushFrames
batch, and OpenEpisode requests (a client-given plan, a rules task, a tiny PNG).
"""

import hashlib
import pathlib
import re
import struct
import sys
import zlib

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))

from t2reward.v1 import reward_pb2 as pb  # noqa: E402

CORPUS = ROOT / "fuzz" / "corpus"


def write(target: str, data: bytes) -> None:
    # Named by content, as libFuzzer names what it adds.
    name = hashlib.sha1(data).hexdigest()
    (CORPUS / target / name).write_bytes(data)


def examples() -> list[str]:
    doc = (ROOT / "crates" / "affordance" / "language-reference.md").read_text()
    return [m.group(1) for m in re.finditer(r"# example: [^\n]+\n(.*?)```", doc, re.S)]


HOSTILE = [
    "",
    "def satisfied(boxes):\n",
    'def satisfied(boxes):\n    return shrnk(boxes["red bowl"], 1, 1)\n',
    'def satisfied(boxes):\n    return boxes["blue bowl"]\n',
    "def satisfied(boxes):\n    x = " + "(" * 200 + "1" + ")" * 200 + "\n    return workspace()\n",
    "def satisfied(boxes):\n    x = 1" + "+1" * 3000 + "\n    return workspace()\n",
    'def satisfied(boxes):\n    b = boxes["red bowl"]\n    return expand(b, 1e308 * 1e308, 0)\n',
    'def satisfied(boxes):\n    b = boxes["red bowl"]\n    z = b.width - b.width\n    return shrink(b, z / z, 0)\n',
    'def satisfied(boxes):\n    r = boxes["red bowl"]\n    u = r\n'
    + "".join(f"    u = u | left_of(r, {i}, 1)\n" for i in range(40))
    + "    return u - shrink(r, 1, 1)\n",
    "def satisfied(boxes):\n\treturn workspace()\n",
    "def unsatisfied(boxes):\n    return workspace()\n\ndef satisfied(boxes):\n    return satisfied(boxes)\n",
    "import os\nos.system('true')\n",
    'def satisfied(boxes):\n    return boxes["red cube"].center.x.y\n',
]


def box(x1, y1, x2, y2):
    return pb.BoundingBox(x1=x1, y1=y1, x2=x2, y2=y2)


def det(label, b, score=0.9):
    return pb.Detection(label=label, box=b, score=score)


def frame(index, cube=(100, 300, 130, 330), decision=True, extra=()):
    return pb.Frame(
        index=index,
        detections=[det("red cube", box(*cube)), det("red bowl", box(400, 250, 500, 330)), *extra],
        decision=decision,
    )


NAN = float("nan")
BAD_FRAMES = [
    frame(0),
    frame(1, cube=(NAN, 300, 130, 330)),
    frame(2, cube=(130, 300, 100, 330)),
    frame(3, cube=(5000, 5000, 5100, 5100)),
    frame(4, extra=[det("", box(1, 1, 2, 2))]),
    frame(5, extra=[det("red cube", box(420, 260, 450, 290), 0.99)]),
    frame(6, extra=[det("red cube", box(1, 1, 2, 2), 1.5)]),
    frame(7, extra=[det("blue cube", box(1, 1, 2, 2))]),
    pb.Frame(index=8, detections=[pb.Detection(label="red cube")]),
]

INSIDE = (
    'def satisfied(boxes):\n    c = boxes["red bowl"]\n'
    "    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n\n"
    "def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"
)


def tiny_png(width: int, height: int) -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    rows = b"".join(b"\x00" + b"\x80\x80\x80" * width for _ in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def open_requests() -> list[pb.OpenEpisodeRequest]:
    plan = pb.PlanOverrides(
        objects=["red cube", "red bowl"],
        subgoals=[
            pb.SubgoalSpec(
                text="The red cube is inside the red bowl.",
                target="red cube",
                references=["red bowl"],
            )
        ],
        initial_status=[False],
        affordances=[INSIDE],
    )
    detections = [det("red cube", box(100, 300, 130, 330)), det("red bowl", box(400, 250, 500, 330))]
    size = pb.ImageSize(width=640, height=480)
    return [
        pb.OpenEpisodeRequest(
            task="Put the red cube in the red bowl",
            image_size=size,
            plan=plan,
            initial_detections=detections,
            filter=pb.FilterSettings(seed=3, particles=32, decision_interval=5),
        ),
        pb.OpenEpisodeRequest(
            task="Put the red cube in the red bowl",
            image_size=size,
            initial_detections=detections,
            labels={"env": "fuzz"},
        ),
        pb.OpenEpisodeRequest(
            task="Put the red cube in the red bowl",
            image=tiny_png(8, 6),
            initial_detections=[det("red cube", box(1, 1, 3, 3)), det("red bowl", box(4, 2, 7, 5))],
            filter=pb.FilterSettings(reward_mode=pb.REWARD_MODE_ABS, trace_length=4),
        ),
    ]


def main() -> None:
    for program in examples() + HOSTILE:
        write("affordance_compile", program.encode())
    for f in BAD_FRAMES:
        write("request_validation", pb.StreamFramesRequest(episode_id="0" * 32, frame=f).SerializeToString())
    batch = [frame(i, cube=(100 + 8 * i, 300, 130 + 8 * i, 330), decision=i % 5 == 4) for i in range(10)]
    write("request_validation", pb.PushFramesRequest(episode_id="0" * 32, frames=batch).SerializeToString())
    write(
        "request_validation",
        pb.PushFramesRequest(episode_id="0" * 32, frames=[frame(3), frame(2)]).SerializeToString(),
    )
    for request in open_requests():
        write("request_validation", request.SerializeToString())


if __name__ == "__main__":
    main()
