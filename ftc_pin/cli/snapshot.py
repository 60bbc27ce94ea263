"""``ftc-pin snapshot``: one pose of an arm rendered off-screen to PNG (meshcat + headless Chromium)."""

from __future__ import annotations

import numpy as np

from ftc_pin.exceptions import InvalidParameter

#: Largest image side accepted [px] (a larger one is refused, not attempted).
MAX_SIDE = 8192


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InvalidParameter(f"--size must look like 640x480, got '{text}'.") from None
    if not (16 <= w <= MAX_SIDE and 16 <= h <= MAX_SIDE):
        raise InvalidParameter(f"--size must be between 16x16 and {MAX_SIDE}x{MAX_SIDE} pixels, "
                               f"got '{text}'.")
    return w, h


def cmd_snapshot(args) -> int:
    """``ftc-pin snapshot``: size, camera, --out and the browser are checked before loading."""
    from ftc_pin._outputs import OutputFolder
    from ftc_pin._validation import output_file
    from ftc_pin.cli.args import configuration, require_browser, require_finite, robot_from_args
    from ftc_pin.render.snapshots import Camera, snapshot

    size = _size(args.size)
    out = output_file(args.out, "--out", suffixes=(".png",), force=True)
    folder = OutputFolder(out.parent, command="snapshot", names=(out.name,), force=args.force)
    camera = None
    if args.camera is not None:
        require_finite("--camera", args.camera, ("x", "y", "z", "target x", "target y", "target z"))
        camera = Camera(position=tuple(args.camera[:3]), target=tuple(args.camera[3:]))
        if np.allclose(args.camera[:3], args.camera[3:]):
            raise InvalidParameter("--camera: the position and the target are the same point; "
                                   "move the camera away from what it looks at.")
    require_browser("ftc-pin snapshot")
    robot, locked = robot_from_args(args, load_visuals=True)
    q = configuration(robot, args.q) if args.q is not None else np.asarray(robot.home)
    with folder:
        path = snapshot(robot, q, out, size=size, camera=camera)
    note = f" (locked: {', '.join(locked)})" if locked else ""
    print(f"wrote {path}: {robot.name}{note} at q = {np.array2string(q, precision=3)}")
    return 0


def register(sub) -> None:
    """The ``ftc-pin snapshot`` sub-command."""
    from ftc_pin.cli.args import add_force, add_robot_arguments

    p = sub.add_parser("snapshot", help="render one pose of an arm to PNG, off-screen")
    add_robot_arguments(p)
    p.add_argument("--q", nargs="+", type=float, metavar="X",
                   help="configuration, nq numbers (a continuous joint takes cos θ, sin θ; "
                        "default: home)")
    p.add_argument("--out", default="snapshot.png", metavar="FILE.png",
                   help="PNG file (default snapshot.png)")
    add_force(p, "image")
    p.add_argument("--size", default="640x480", metavar="WxH",
                   help="image width x height in pixels (default 640x480)")
    p.add_argument("--camera", nargs=6, type=float, metavar="X",
                   help="camera position x y z and target x y z [m] (default: framed automatically)")
    p.set_defaults(func=cmd_snapshot)
