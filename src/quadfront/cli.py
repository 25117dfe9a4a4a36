"""The ``quadfront`` command: mesh, quality, plot, bench, train, examples.

Exit codes: 0 success; 1 ``quality --domain`` found the mesh invalid; 2 bad input or options
(one ``error:`` line on stderr, no output file); 3 an internal error (a bug: please report it;
``QUADFRONT_DEBUG=1`` shows the traceback); 130 interrupted; 141 stdout closed early.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from quadfront import __version__, examples
from quadfront.improve.pipeline import CLEANUPS, DEFAULT_CLEANUP, LAYERS_CLEANUP
from quadfront.meshing import DEFAULT_POLICY, POLICIES
from quadfront.sizing import DEFAULT_ELEMENTS_PER_TURN, DEFAULT_GRADATION
from quadfront.errors import DomainError, OptionError, QuadfrontError

__all__ = ["main"]

EXIT_OK = 0
EXIT_INVALID = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

_COLORS = ("quality", "region")
_FORWARDED = ("bench", "train")


class _UsageError(Exception):
    """A command line argparse refused; reported as one line with exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("QUADFRONT_DEBUG", "") not in ("", "0")
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    try:
        return _run(argv)
    except SystemExit as exc:  # --help, --version, and forwarded runners that exit
        return _exit_code(exc)
    except KeyboardInterrupt:
        return _fail("interrupted", EXIT_INTERRUPTED)
    except BrokenPipeError:  # `quadfront ... | head`: the reader left; stop quietly
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (_UsageError, QuadfrontError) as exc:
        if debug:
            traceback.print_exc()
        return _fail(_one_line(exc), EXIT_USAGE)
    except ImportError as exc:  # an optional dependency a format or command needs
        if debug:
            traceback.print_exc()
        hint = f" (pip install {exc.name.split('.')[0]})" if exc.name else ""
        return _fail(f"{_one_line(exc)}{hint}", EXIT_USAGE)
    except OSError as exc:  # the environment (permissions, full disk), not quadfront
        if debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or _one_line(exc)}", EXIT_USAGE)
    except Exception as exc:  # noqa: BLE001 (the last line of defence: no traceback for users)
        if debug:
            traceback.print_exc()
        return _fail(f"internal error: {type(exc).__name__}: {_one_line(exc)} "
                     "(a bug; QUADFRONT_DEBUG=1 shows the traceback)", EXIT_INTERNAL)
    finally:
        warnings.showwarning = shown


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one ``warning:`` line on stderr (e.g. what a drawing held but was not read)."""
    print(f"warning: {_one_line(message)}", file=sys.stderr if file is None else file)


def _run(argv: list[str]) -> int:
    from quadfront.kernels import compile_notice

    notice = compile_notice()  # a line on stderr if the numba kernels are not cached yet
    try:
        if argv and argv[0] == "bench":
            return _bench(argv[1:])
        if argv and argv[0] == "train":
            return _train(argv[1:])
        args = _parser().parse_args(argv)
        if args.command is None:
            raise _UsageError("missing command: mesh, quality, plot, bench, train, warmup or "
                              "examples (see 'quadfront --help')")
        return args.func(args)
    finally:
        notice.finish()


# --- the parser --------------------------------------------------------------------------------


def _parser() -> _Parser:
    top = _Parser(prog="quadfront", allow_abbrev=False, description="All-quadrilateral meshes "
                  "of planar domains by the advancing front method.")
    top.add_argument("--version", action="version", version=f"quadfront {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("mesh", help="mesh a domain", allow_abbrev=False,
                       description="Mesh a planar domain with all quads; print a one-line summary.")
    p.add_argument("domain", metavar="DOMAIN",
                   help="GeoJSON, WKT, DXF or SVG file, inline WKT/GeoJSON text, or the name of "
                        "a shipped example (see 'quadfront examples')")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="mesh file to write, format by extension (.vtu, .vtk, .msh, .xdmf, "
                        ".inp, ...); default: write nothing, only report")
    p.add_argument("--size", metavar="H", type=_number,
                   help="approximate element size in domain units "
                        "(default: 0.05 times the larger side of the bounding box)")
    p.add_argument("--size-field", metavar="FILE",
                   help="a size field: a .json file (distance thresholds, grids, lists of them; "
                        "see README, Sizing) or a .npz grid with arrays x, y, h; with --size, "
                        "the smaller of the two")
    p.add_argument("--elements-per-turn", metavar="N", type=_number,
                   default=DEFAULT_ELEMENTS_PER_TURN,
                   help="boundary edges per full turn of a curve, 0 for no curvature refinement "
                        f"(default: {DEFAULT_ELEMENTS_PER_TURN:g})")
    p.add_argument("--gradation", metavar="G", type=_number, default=DEFAULT_GRADATION,
                   help="neighbouring elements differ in size by at most this factor "
                        f"(default: {DEFAULT_GRADATION:g})")
    p.add_argument("--policy", default=DEFAULT_POLICY,
                   help=f"decision policy: {', '.join(POLICIES)} (default: {DEFAULT_POLICY})")
    p.add_argument("--search", type=int, default=1, metavar="K",
                   help="with --policy net: the best of K episodes by R_fin, the network's own "
                        "and K-1 taking its close calls either way (K times the time)")
    p.add_argument("--plot", metavar="PNG", help="also draw the mesh into this PNG file")
    p.add_argument("--color", choices=_COLORS, help="colour the faces of the plot")
    p.add_argument("--json", action="store_true", help="print one JSON object instead")
    p.add_argument("--progress", action="store_true",
                   help="report the advancing front's quads on stderr as it goes")
    p.add_argument("--no-smooth", action="store_true", help="skip the final smoothing")
    p.add_argument("--cleanup", choices=CLEANUPS, default=None,
                   help="the topological clean-up of extraordinary points: greedy, learned or "
                        f"none (default: {DEFAULT_CLEANUP}; {LAYERS_CLEANUP} with layers)")
    p.add_argument("--no-cleanup", action="store_true", help="the same as --cleanup none")
    p.add_argument("--boundary-tolerance", metavar="T", default="0.05h",
                   help="how far the mesh boundary may run from the input boundary: a distance "
                        "in domain units, or a number followed by h, times the local element "
                        "size (default: 0.05h)")
    p.add_argument("--keep-vertices", action="store_true",
                   help="make every input vertex a mesh vertex")
    p.add_argument("--hold-size", action="store_true", help="keep the rows of converging "
                   "fronts near the size (fewer, larger quads in discs; a few more EPs)")
    p.add_argument("--workers", metavar="N", type=int, default=1,
                   help="mesh on N local dask worker processes: one domain is cut into N "
                        "conformal parts and stitched; a batch (DOMAIN a glob or a directory) "
                        "meshes N domains at once (default: 1, in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="the same on an existing dask.distributed cluster (tcp://HOST:PORT); "
                        "one domain is then cut into --workers parts")
    p.add_argument("--validate", choices=("full", "parts"), default="full",
                   help="one domain on workers: check the stitched mesh here (full), or each "
                        "part on its worker and the stitch here (parts; default: full)")
    p.add_argument("--format", metavar="EXT", default=".vtu",
                   help="a batch: the mesh file type written into OUT/ (default: .vtu)")
    p.add_argument("--max-elements", metavar="N", type=int, default=5_000_000,
                   help="refuse sizes or size fields that would give more quads than this "
                        "(estimated as the integral of 1/h^2; default: 5000000)")
    p.add_argument("--boundary-layers", metavar="N", type=int, default=0,
                   help="add N boundary layers after meshing (paper Fig. 7 templates)")
    p.add_argument("--bl-thickness", metavar="T", type=_number,
                   help="height of the first boundary layer (default: size / 10)")
    p.add_argument("--bl-growth", metavar="G", type=_number, default=1.2,
                   help="growth ratio of the layers toward the interior (default: 1.2)")
    p.add_argument("--bl-on", choices=("holes", "outer", "all"), default="holes",
                   help="which boundaries get layers (default: holes)")
    p.set_defaults(func=_cmd_mesh)

    p = sub.add_parser("quality", help="report the quality of a mesh file", allow_abbrev=False,
                       description="Print the quality report of a quad mesh file; with --domain "
                                   "also check it against the domain (exit 1 if invalid).")
    p.add_argument("mesh_file", metavar="MESH", help="mesh file (.vtu, .msh, .inp, ...)")
    p.add_argument("--domain", metavar="DOMAIN",
                   help="check the mesh against this domain (file or example name)")
    p.add_argument("--boundary-tolerance", metavar="T", default="0.05h",
                   help="with --domain: how far the mesh boundary may run from the domain's "
                        "(domain units, or a number followed by h: times the local element "
                        "size; default: 0.05h)")
    p.add_argument("--size", metavar="H", type=_number,
                   help="with --domain: the size the mesh was made with (the local element size "
                        "counts as at least H/8, as when meshing; default: the longest boundary "
                        "edge)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead")
    p.set_defaults(func=_cmd_quality)

    p = sub.add_parser("plot", help="draw a mesh file into a PNG", allow_abbrev=False,
                       description="Draw a quad mesh file (edges and extraordinary points).")
    p.add_argument("mesh_file", metavar="MESH", help="mesh file (.vtu, .msh, .inp, ...)")
    p.add_argument("-o", "--output", metavar="PNG", required=True, help="PNG file to write")
    p.add_argument("--color", choices=_COLORS, help="colour the faces")
    p.set_defaults(func=_cmd_plot)

    sub.add_parser("bench", help="run the benchmarks (quadfront bench --help)", add_help=False)
    sub.add_parser("train", help="make teacher data or train the learned policy "
                                 "(quadfront train data|sl|rl|net|cleanup --help)", add_help=False)

    p = sub.add_parser("warmup", help="compile the numba kernels ahead (once after installing)",
                       allow_abbrev=False,
                       description="Compile (or load from the cache) every kernel that meshing "
                                   "can call: the first `quadfront mesh` is then fast.")
    p.set_defaults(func=_cmd_warmup)

    p = sub.add_parser("examples", help="list the shipped example domains", allow_abbrev=False,
                       description="List the example domains; their names work as DOMAIN.")
    p.set_defaults(func=_cmd_examples)
    return top


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


# --- commands ----------------------------------------------------------------------------------


def _progress():
    """``callback(front, step)`` for ``--progress``: the quads the front has made, on one
    stderr line (each region's loop calls it every few hundred steps and at its end)."""
    from quadfront.engine.protocol import C_NQ

    finished: dict[int, int] = {}            # each region's front (its quad array) -> quads
    held = []                                # those arrays, so no id is reused

    def report(front, step: int) -> None:
        if id(front.Q) not in finished:
            held.append(front.Q)
        finished[id(front.Q)] = int(front.C[C_NQ])
        print(f"\radvancing front: {sum(finished.values())} quads", end="", file=sys.stderr,
              flush=True)

    return report


def _mesh_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of ``quadfront.mesh`` that the options of ``mesh`` give."""
    size = args.size
    if args.size_field:
        size = args.size_field if size is None else [size, args.size_field]
    return dict(size=size, policy=args.policy, elements_per_turn=args.elements_per_turn,
                gradation=args.gradation, smooth=not args.no_smooth, cleanup=_cleanup(args),
                max_elements=args.max_elements,
                boundary_tolerance=args.boundary_tolerance, keep_vertices=args.keep_vertices,
                boundary_layers=args.boundary_layers, bl_thickness=args.bl_thickness,
                bl_growth=args.bl_growth, bl_on=args.bl_on, search=args.search,
                hold_size=args.hold_size)


def _cmd_mesh(args: argparse.Namespace) -> int:
    from quadfront import batch
    from quadfront.io import check_extension
    from quadfront.meshing import mesh

    if batch.is_batch(args.domain, args.output):
        return _cmd_mesh_batch(args)
    parallel = args.workers != 1 or args.scheduler is not None

    # Everything that can be refused is refused before meshing.
    out = _writable(args.output, check_extension) if args.output else None
    png = _writable(args.plot, _check_png) if args.plot else None
    if args.color and not png:
        raise OptionError("--color colours the plot: give --plot PNG too")
    src = _domain_source(args.domain)

    if parallel:  # one domain cut into parts meshed on workers (quadfront.parallel)
        from quadfront import parallel as _parallel

        opts = _mesh_options(args)
        if opts.pop("search") != 1:
            raise OptionError("--search meshes the whole domain K times: not with --workers")
        m = _parallel.mesh(src, **opts, workers=args.workers,
                           scheduler=args.scheduler, validate=args.validate,
                           on_part=_parallel.report_part if args.progress else None)
    else:
        m = mesh(src, **_mesh_options(args), callback=_progress() if args.progress else None)
    if args.progress:
        print(file=sys.stderr)

    written: list[Path] = []
    try:
        if out is not None:
            from quadfront.io import files_written

            written.extend(files_written(m.write(out)))
        if png is not None:
            written.append(m.save_png(png, color=args.color, region=m.region))
    except BaseException:
        for path in written:  # no half of the outputs either
            path.unlink(missing_ok=True)
        raise

    rep = m.report()
    n_fallbacks = int(rep.get("fallbacks_total",
                              sum(int(v) for v in rep.get("fallbacks", {}).values())))
    if args.json:
        _print_json({"domain": args.domain, "output": _str(out), "plot": _str(png),
                     "units": getattr(m.domain, "units", None),
                     **rep, "fallbacks_total": n_fallbacks})
    else:
        from quadfront.quality import format_summary

        line = (f"{format_summary(rep)}; {n_fallbacks} guard fallbacks in "
                f"{rep.get('steps', 0)} steps; boundary within "
                f"{rep['boundary_distance'] / rep['size']:.3g} h of the input")
        if rep.get("layers"):
            line += (f"; {rep['layers']} layers, first height {rep['layer_first_height']:.3g}, "
                     f"growth {rep['layer_growth']:.3g}, {rep['layer_eps_added']} EPs added, "
                     f"worst aspect {rep['aspect_worst_without_layers']:.3g} -> "
                     f"{rep['aspect_worst']:.3g}")
            for w in rep.get("layer_warning_text", [])[:3]:
                print(f"warning: {w}", file=sys.stderr)
        if rep.get("constraints"):
            line += (f"; {rep['constraints']} embedded constraints on {rep['constraint_edges']} "
                     f"edges, quads on them: scaled Jacobian worst "
                     f"{rep['constraint_sj_worst']:.2f} mean {rep['constraint_sj_mean']:.2f}")
        if rep.get("parallel"):
            from quadfront.parallel import summary

            line += "; " + summary(rep["parallel"])
        if getattr(m.domain, "units", None):
            line += f"; drawing units {m.domain.units}"
        if written:
            line += "; wrote " + ", ".join(str(p) for p in written)
        print(line)
    return EXIT_OK


def _cmd_mesh_batch(args: argparse.Namespace) -> int:
    """``quadfront mesh PATTERN -o OUTDIR/``: every domain of PATTERN, a summary line each."""
    from quadfront import batch
    from quadfront.progress import Ticker

    if args.json:
        raise OptionError("--json prints one mesh's report: a batch prints a line per domain")
    files = batch.domains_of(args.domain)
    out_dir = Path(args.output) if args.output else None
    ext = args.format if args.format.startswith(".") else "." + args.format
    if out_dir is not None:
        from quadfront.io import check_extension

        check_extension(Path("x" + ext))
        out_dir.mkdir(parents=True, exist_ok=True)
    plot_dir = None
    if args.plot:
        plot_dir = Path(args.plot)
        if plot_dir.suffix.lower() == ".png":
            raise OptionError("in a batch --plot is a directory (one PNG per domain)")
        plot_dir.mkdir(parents=True, exist_ok=True)
    stems = [f.stem for f in files]
    if len(set(stems)) < len(stems):  # parts/a.geojson and parts/a.dxf, or a/x and b/x
        stems = [str(f.with_suffix("")).replace(os.sep, "_").strip("_") for f in files]
    tasks = [batch.Task(str(f), str(out_dir / (s + ext)) if out_dir else None,
                        str(plot_dir / (s + ".png")) if plot_dir else None,
                        _mesh_options(args), args.color) for f, s in zip(files, stems)]
    ticker = Ticker(len(tasks), "meshing", unit="domain", lines=False)
    t0 = time.perf_counter()

    def done(rec: dict) -> None:
        ticker(Path(rec["domain"]).name)

    records = batch.run(tasks, workers=args.workers, scheduler=args.scheduler, on_done=done)
    ticker.close()
    failed = 0
    for rec in records:
        if rec["status"] == "meshed":
            print(f"{rec['domain']}: {rec['quads']} quads, {rec['time_s']:.2f} s; scaled "
                  f"Jacobian worst {rec['sj_worst']:.2f} mean {rec['sj_mean']:.2f}; "
                  f"EP {100 * rec['ep_frac']:.1f}%"
                  + (f"; wrote {', '.join(rec['wrote'])}" if rec["wrote"] else ""))
        else:
            failed += 1
            print(f"{rec['domain']}: FAILED: {rec['error']}")
    quads = sum(r.get("quads", 0) for r in records)
    wall = time.perf_counter() - t0
    print(f"{len(records) - failed} of {len(records)} domains meshed, {quads} quads, "
          f"{wall:.1f} s wall ({quads / max(wall, 1e-9):.0f} quads/s), "
          f"{args.workers if not args.scheduler else args.scheduler} worker(s)")
    return EXIT_OK if failed == 0 else EXIT_INVALID


def _cmd_quality(args: argparse.Namespace) -> int:
    from quadfront.io import read
    from quadfront.quality import format_summary, report

    points, quads, _ = read(args.mesh_file)
    rep = report(points, quads)
    reasons: list[str] | None = None
    if args.domain:
        from quadfront.domain import load
        import numpy as np

        from quadfront.seeding import MIN_SIZE_DIVISOR
        from quadfront.topology import boundary_edges
        from quadfront.validate import boundary_distance, check

        dom = load(_domain_source(args.domain))
        # the local element size never counts below the seeder's floor, 1/8 of the size asked
        # (--size; by default the longest boundary edge stands for it)
        if args.size is not None:
            floor = args.size / MIN_SIZE_DIVISOR
        else:
            be = boundary_edges(np.asarray(quads, dtype=np.int64))
            e = points[be[:, 1]] - points[be[:, 0]]
            floor = float(np.hypot(e[:, 0], e[:, 1]).max(initial=0.0)) / MIN_SIZE_DIVISOR
        reasons = check(points, quads, dom, boundary_tolerance=args.boundary_tolerance,
                        min_size=floor)
        rep["boundary_tolerance"] = args.boundary_tolerance
        rep["boundary_distance"] = boundary_distance(points, quads, dom)

    if args.json:
        extra = {} if reasons is None else {"valid": not reasons, "reasons": reasons}
        _print_json({"mesh": args.mesh_file, **rep, **extra})
    else:
        print(format_summary(rep))
        if reasons is not None:
            print(f"boundary: Hausdorff distance {rep['boundary_distance']:.3g} to the domain's "
                  f"(tolerance {rep['boundary_tolerance']})")
            if reasons:
                print(f"INVALID ({len(reasons)} problems):")
                for reason in reasons:
                    print(f"  {reason}")
            else:
                print("VALID")
    return EXIT_INVALID if reasons else EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from quadfront.io import read
    from quadfront.plot import save_png

    png = _writable(args.output, _check_png)
    points, quads, region = read(args.mesh_file)
    save_png(png, points, quads, color=args.color, region=region)
    print(f"wrote {png} ({len(quads)} quads)")
    return EXIT_OK


def _cmd_warmup(args: argparse.Namespace) -> int:
    from quadfront.kernels import compile_notice, warmup

    t0 = time.perf_counter()
    notice = compile_notice()
    warmup()
    notice.finish()
    print(f"warmup: {notice.compiled} kernels compiled, {time.perf_counter() - t0:.1f} s"
          + ("" if notice.compiled else " (all cached already)"))
    return EXIT_OK


def _cmd_examples(args: argparse.Namespace) -> int:
    for name in examples.names():
        print(name)
    return EXIT_OK


def _bench(argv: list[str]) -> int:
    try:
        from quadfront.bench.commands import main as bench_main
    except ImportError as exc:
        if getattr(exc, "name", None) == "gmsh":
            raise OptionError("the benchmarks need Gmsh: pip install 'quadfront[bench]'") from exc
        raise OptionError(f"the benchmarks are not available: {_one_line(exc)}") from exc
    return int(bench_main(argv) or 0)


_TRAIN = {"data": "quadfront.learn.data", "sl": "quadfront.learn.train_sl",
          "rl": "quadfront.learn.train_rl", "cleanup": "quadfront.learn.train_cleanup",
          "net": "quadfront.learn.train_net"}


def _train(argv: list[str]) -> int:
    """``quadfront train data|sl|rl|net|cleanup ...``: teacher data and replay, supervised or RL
    training, the learned clean-up's scorer."""
    if not argv or argv[0] not in _TRAIN:
        raise OptionError("usage: quadfront train data|sl|rl|net|cleanup [options] "
                          "(quadfront train sl --help for the options)")
    import importlib

    try:
        module = importlib.import_module(_TRAIN[argv[0]])
        if argv[0] in ("sl", "rl", "cleanup"):
            import torch  # noqa: F401  (only the training needs it)
    except ImportError as exc:
        raise OptionError("training needs quadfront[learn]: pip install '.[learn]' "
                          f"({_one_line(exc)})") from exc
    return int(module.main(argv[1:]) or 0)


# --- helpers -----------------------------------------------------------------------------------


def _cleanup(args: argparse.Namespace) -> str | bool:
    """The clean-up of ``--cleanup`` / ``--no-cleanup`` (True: ``mesh()``'s default)."""
    if args.no_cleanup and args.cleanup not in (None, "none"):
        raise OptionError(f"--no-cleanup contradicts --cleanup {args.cleanup}")
    return "none" if args.no_cleanup else (args.cleanup or True)


def _domain_source(arg: str) -> Any:
    """A path for ``arg`` if the file exists, else the example of that name, else inline text."""
    path = Path(arg)
    try:
        exists = path.exists()
    except OSError:  # e.g. inline text too long for a file name
        exists = False
    if exists:
        return path
    if arg.removesuffix(".geojson") in examples.names() and "/" not in arg and os.sep not in arg:
        return examples.path(arg)
    if arg.lstrip()[:1] in ("{", "[") or "(" in arg:
        return arg  # inline GeoJSON / WKT: quadfront.domain.load reads it or says why not
    raise DomainError(f"file not found: {arg} (nor an example name; 'quadfront examples' "
                      "lists them)")


def _writable(arg: str, check: Any) -> Path:
    path = Path(arg)
    check(path)
    if path.is_dir():
        raise OptionError(f"cannot write '{path}': it is a directory")
    if not path.parent.is_dir():
        raise OptionError(f"cannot write '{path}': directory '{path.parent}' does not exist")
    return path


def _check_png(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise OptionError(f"the plot file must end in .png, got '{path}'")


def _print_json(obj: dict) -> None:
    print(json.dumps(_jsonable(obj), allow_nan=False))


def _jsonable(x: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays unwrapped, non-finite floats as null."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        return _jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return str(x)


def _str(path: Path | None) -> str | None:
    return None if path is None else str(path)


def _one_line(exc: BaseException) -> str:
    text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


def _fail(message: str, code: int) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a real file (tests)
        pass


def _exit_code(exc: SystemExit) -> int:
    if exc.code is None:
        return EXIT_OK
    if isinstance(exc.code, int):
        return exc.code
    print(exc.code, file=sys.stderr)  # sys.exit("message") convention
    return EXIT_USAGE
