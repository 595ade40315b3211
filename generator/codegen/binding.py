"""Python binding to a generated C folder (``multiarm generate``), through ctypes.

``load(dir)`` compiles the folder's sources with gcc (``-O2 -shared -fPIC``) into a cache
directory keyed by a hash of the sources and the flags (``<build cache>/<hash>``, the build cache
of ``generator.resources``: ``$MULTIARM_BUILD_CACHE`` or the user's cache folder), loads the
shared library and returns a ``GeneratedModel``: one method per function of the manifest,
taking numpy arrays (any layout; matrices in their natural 2-D shape) and returning numpy arrays
shaped as the manifest says (vectors 1-D), i.e. the same values a ``SymbolicSystem`` /
``SymbolicArm`` Function returns.

    lib = load("generated/dual_puma560_rod")
    H = lib.H(theta)                     # (n, 6r), the description's payload
    H = lib.H(theta, payload)            # another payload (10: m, c, inertia)
    h, f_a = lib.sensor(theta, dtheta, f_h, sdot_a)
    T = lib.arm0_fk(q0)

A function whose last input is ``payload`` may be called without it: the manifest's
``payload_default`` (the description's object) is passed, as ``SymbolicSystem`` does.

``agreement(lib, model, ...)`` evaluates every function of the compiled C and of the CasADi
model at random states and returns the worst relative differences; and since a GeneratedModel
has the callables ``generator.reference.check.check_system`` uses (arm_terms, J,
closed_chain_dynamics),
``check_system(system, model=load(dir))`` checks the compiled C against Pinocchio's closed
chain (what ``multiarm check SYSTEM --generated DIR`` runs).

A GeneratedModel owns one work struct, so it is not re-entrant: use one per thread.
"""

from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.accuracy import relative_error, worse
from ..model.forward_dynamics import ChainDynamics, closed_chain_dynamics
from ..model.symbolic_system import OBJECT_TERMS
from ..resources import build_cache
from .api import API_VERSION

CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC")


class APIVersionError(RuntimeError):
    """A generated folder of another C API version than this multiarm's."""


class FolderIntegrityError(ValueError):
    """A generated folder whose files are not the ones its manifest vouches for."""


def read_manifest(directory: str | Path) -> dict:
    """The folder's manifest.json, refused unless its API version is this package's and every
    file it lists under ``sha256`` is there with that digest (``verify_files``)."""
    path = Path(directory) / "manifest.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:  # a corrupt manifest: say which file, not just the JSON error
        raise FolderIntegrityError(
            f"{path} is not valid JSON ({exc}); regenerate the folder (multiarm generate)"
        ) from None
    if not isinstance(manifest, dict):
        raise FolderIntegrityError(f"{path} is not a manifest of multiarm generate")
    got = manifest.get("api_version", 1)
    if got != API_VERSION:
        raise APIVersionError(
            f"{path}: generated C API version {got}, this multiarm binds "
            f"version {API_VERSION}; regenerate the folder (multiarm generate)"
        )
    verify_files(Path(directory), manifest)
    return manifest


def verify_files(directory: Path, manifest: dict) -> None:
    """Every file of the manifest's ``sha256`` exists with its digest; ``FolderIntegrityError``
    naming the first that does not (or the manifest, when it has no digests)."""
    digests = manifest.get("sha256")
    if not isinstance(digests, dict) or not digests:
        raise FolderIntegrityError(
            f"{directory / 'manifest.json'} lists no file digests (an older multiarm wrote it); "
            "regenerate the folder (multiarm generate)"
        )
    for name, want in digests.items():
        path = directory / name
        try:
            got = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise FolderIntegrityError(
                f"{path}: {exc.strerror or exc}; regenerate the folder (multiarm generate)"
            ) from None
        if got != want:
            raise FolderIntegrityError(
                f"{path} is not the file multiarm generated (its SHA-256 differs from the "
                "manifest's); regenerate the folder (multiarm generate) instead of editing it"
            )


def _sources(directory: Path, manifest: dict) -> list[Path]:
    files = manifest["files"]
    return [directory / files["header"]] + [directory / s for s in files["sources"]]


_ENVIRONMENT = {
    "No space left on device": errno.ENOSPC,
    "Disk quota exceeded": errno.EDQUOT,
    "Read-only file system": errno.EROFS,
    "Permission denied": errno.EACCES,
    "Cannot allocate memory": errno.ENOMEM,
}
"""Compiler messages that are the machine's, not the code's."""


def compile_failure(what: str, cmd: list[str], stderr: str, where: Path) -> Exception:
    """The exception for a failed compile: an OSError naming ``where`` (the build cache folder)
    when the compiler ran out of space, memory or permission — one line for the user, not a bug
    — else a RuntimeError with the command and the compiler's messages."""
    for text, code in _ENVIRONMENT.items():
        if text in stderr:
            return OSError(code, f"{text} (while compiling {what})", str(where))
    return RuntimeError(f"compiling {what} failed:\n{' '.join(cmd)}\n{stderr}")


def build(
    directory: str | Path,
    precision: str | None = None,
    cc: str = "gcc",
    extra_flags: tuple[str, ...] = (),
) -> Path:
    """Compile a generated folder into a shared library (cached); returns its path."""
    directory = Path(directory)
    manifest = read_manifest(directory)
    precision = precision or manifest["precision"]
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be 'double' or 'float', got {precision!r}")
    macro = manifest["precision_macro"]
    flags = list(CFLAGS) + [f"-D{macro}={1 if precision == 'float' else 0}"] + list(extra_flags)
    sources = _sources(directory, manifest)
    h = hashlib.sha256()
    h.update(json.dumps([cc, flags]).encode())
    for s in sources:
        h.update(s.name.encode() + b"\0" + s.read_bytes() + b"\0")
    out_dir = build_cache() / h.hexdigest()[:24]
    lib = out_dir / f"lib{manifest['prefix']}.so"
    if lib.is_file():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=out_dir)
    os.close(fd)
    cmd = [cc, *flags, *[str(s) for s in sources if s.suffix == ".c"], "-o", tmp, "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise compile_failure(str(directory), cmd, proc.stderr, out_dir)
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


@dataclass
class _Fn:
    name: str
    c_name: str
    inputs: list[dict]
    outputs: list[dict]
    summary: str


class GeneratedModel:
    """The compiled functions of one generated folder (see the module docstring)."""

    def __init__(self, directory: str | Path, precision: str | None = None, cc: str = "gcc"):
        self.directory = Path(directory)
        self.manifest = read_manifest(self.directory)
        self.precision = precision or self.manifest["precision"]
        self.library_path = build(self.directory, self.precision, cc)
        self._lib = ctypes.CDLL(str(self.library_path))
        m = self.manifest
        self.prefix, self.r, self.n = m["prefix"], m["r"], m["n"]
        self.joint_counts = tuple(m["joints_per_arm"])
        self.payload_default = np.asarray(m["payload_default"], dtype=float)
        self.dtype = np.float32 if self.precision == "float" else np.float64
        real = ctypes.c_float if self.precision == "float" else ctypes.c_double
        w = m["work"]

        class Work(ctypes.Structure):  # mirrors <prefix>_work in <prefix>.h
            _fields_ = [
                ("arg", ctypes.c_void_p * w["sz_arg"]),
                ("res", ctypes.c_void_p * w["sz_res"]),
                ("iw", ctypes.c_int * max(1, w["sz_iw"])),
                ("w", real * max(1, w["sz_w"])),
            ]

        self._work = Work()
        self.functions: dict[str, _Fn] = {}
        for f in m["functions"]:
            name = f["c_name"][len(self.prefix) + 1 :]
            fn = _Fn(name, f["c_name"], f["inputs"], f["outputs"], f["summary"])
            cfun = getattr(self._lib, f["c_name"])
            cfun.restype = ctypes.c_int
            cfun.argtypes = [ctypes.c_void_p] * (len(fn.inputs) + len(fn.outputs) + 1)
            self.functions[name] = fn
            setattr(self, name, self._method(fn, cfun))

    def _method(self, fn: _Fn, cfun):
        dtype, work = self.dtype, ctypes.addressof(self._work)

        default = self.payload_default

        def call(*args):
            if fn.inputs and fn.inputs[-1]["name"] == "payload" and len(args) == len(fn.inputs) - 1:
                args = args + (default,)
            if len(args) != len(fn.inputs):
                raise TypeError(
                    f"{fn.name}() takes {len(fn.inputs)} inputs "
                    f"({', '.join(a['name'] for a in fn.inputs)}), got {len(args)}"
                )
            ins = []
            for a, spec in zip(args, fn.inputs, strict=True):
                x = np.asarray(a, dtype=np.float64)
                if x.size != spec["size"]:
                    raise ValueError(
                        f"{fn.name}: input {spec['name']} needs {spec['size']} "
                        f"values (shape {spec['shape']}), got shape {x.shape}"
                    )
                x = x.reshape(spec["shape"]) if x.ndim == 2 else x
                ins.append(np.ascontiguousarray(x.ravel(order="F"), dtype=dtype))
            outs = [np.zeros(spec["size"], dtype=dtype) for spec in fn.outputs]
            rc = cfun(*[x.ctypes.data for x in ins], *[y.ctypes.data for y in outs], work)
            if rc != 0:
                raise RuntimeError(f"{fn.c_name} returned {rc}")
            shaped = [
                y.reshape(spec["shape"], order="F") if spec["shape"][1] > 1 else y
                for y, spec in zip(outs, fn.outputs, strict=True)
            ]
            return shaped[0] if len(shaped) == 1 else tuple(shaped)

        call.__name__ = fn.name
        call.__doc__ = (
            f"{fn.c_name}: {fn.summary}\ninputs: "
            + ", ".join(f"{a['name']} {a['shape']}" for a in fn.inputs)
            + "\noutputs: "
            + ", ".join(f"{a['name']} {a['shape']}" for a in fn.outputs)
        )
        return call

    def closed_chain_dynamics(self, theta, dtheta, tau, f_e=None, payload=None) -> ChainDynamics:
        """The closed chain's forward dynamics (θ̈, ṡ_a, f_a, f_r) from the compiled J,
        J̇θ̇, arm_terms, H, L, M_a, N_a and D_e, by the solve ``SymbolicSystem`` uses
        (``generator.model.forward_dynamics``), so that
        ``generator.reference.check.check_system(system, model=lib)`` checks the compiled C
        against Pinocchio's closed chain."""
        return closed_chain_dynamics(self, self.joint_counts, theta, dtheta, tau, f_e, payload)

    def call_raw(self, name: str, inputs: list, outputs: list[bool]):
        """Call with some outputs NULL (``outputs[k]`` False: not written) and inputs None
        (passed as NULL: read as zeros); returns the outputs as flat arrays (None if NULL)."""
        fn = self.functions[name]
        cfun = getattr(self._lib, fn.c_name)
        ins = [
            None
            if a is None
            else np.ascontiguousarray(
                np.asarray(a, dtype=np.float64).ravel(order="F"), dtype=self.dtype
            )
            for a in inputs
        ]
        outs = [
            np.full(s["size"], np.nan, dtype=self.dtype) if want else None
            for s, want in zip(fn.outputs, outputs, strict=True)
        ]
        rc = cfun(
            *[x.ctypes.data if x is not None else None for x in ins],
            *[y.ctypes.data if y is not None else None for y in outs],
            ctypes.addressof(self._work),
        )
        if rc != 0:
            raise RuntimeError(f"{fn.c_name} returned {rc}")
        return outs


def load(directory: str | Path, precision: str | None = None, cc: str = "gcc") -> GeneratedModel:
    """Compile (cached) and load a generated folder; see ``GeneratedModel``."""
    if shutil.which(cc) is None:
        raise RuntimeError(f"C compiler {cc!r} not found")
    return GeneratedModel(directory, precision, cc)


# ---- agreement with the CasADi model --------------------------------------------------------


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation matrix from a random rotation vector of angle below pi."""
    phi = rng.normal(size=3)
    phi *= rng.uniform(0, 3.0) / np.linalg.norm(phi)
    t = np.linalg.norm(phi)
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]) / t
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def sample_inputs(system, rng: np.random.Generator, spread: float = 0.3, model=None) -> dict:
    """One random state: θ = home + U(±spread), θ̇, σ ~ N(0, 1), damping U(0.01, 0.1), wrist
    wrenches N(0, 10²), object acceleration N(0, 1), random rotations R_e, R_a, control-law
    terms x_p ~ N(0, 1), x_f ~ N(0, 10²), a generalised velocity u ~ N(0, 1) (``velocity``'s
    input), a random physical payload (``random_payload``), and
    with ``model`` (a SymbolicSystem) the step terms of the state (``measure``'s output,
    ``control``'s input). agreement() gives inputs of other names N(0, 1)."""
    n, r = system.n, system.r
    x = {
        "theta": system.home + rng.uniform(-spread, spread, n),
        "dtheta": rng.normal(size=n),
        "sigma": rng.normal(size=n),
        "damping": np.array([rng.uniform(0.01, 0.1)]),
        "f_h": 10 * rng.normal(size=6 * r),
        "sdot_a": rng.normal(size=6),
        "R_e": random_rotation(rng),
        "R_a": random_rotation(rng),
        "x_p": rng.normal(size=6 * r),
        "x_f": 10 * rng.normal(size=6 * r),
        "payload": random_payload(system, rng),
        "u": rng.normal(size=6 * r),
    }
    if model is not None:
        x["terms"] = np.array(
            model.measure(x["theta"], x["dtheta"], x["f_h"], x["sdot_a"], x["payload"])[5]
        ).ravel()
        # the split step's: each arm's arm<i>_measure outputs, stacked by arm for couple
        arms = [
            [
                np.array(v)
                for v in split["measure"](
                    x["theta"][s], x["dtheta"][s], x["f_h"][6 * i : 6 * i + 6]
                )
            ]
            for i, (split, s) in enumerate(zip(model.arm_split, model.slices, strict=True))
        ]
        x["object"] = x["terms"][-OBJECT_TERMS:]
        x["arm_terms"] = [a[5].ravel() for a in arms]
        for k, name in enumerate(("p_b", "R_b", "s_b", "f_b")):
            x[name] = np.column_stack([a[k].ravel(order="F") for a in arms])
    return x


def random_payload(system, rng: np.random.Generator) -> np.ndarray:
    """A physical payload near the description's: mass × U(0.5, 1.5), centre of mass N(0,
    0.05²) m per axis from the description's, inertia R diag(d) Rᵀ with principal moments of
    the description's scaled by U(0.5, 1.5) and lifted to satisfy the triangle inequality, R
    random."""
    obj = system.object
    eig = np.linalg.eigvalsh(np.asarray(obj.inertia, dtype=float)) * rng.uniform(0.5, 1.5, 3)
    eig = np.sort(eig)
    eig[2] = min(eig[2], eig[0] + eig[1])
    rot = random_rotation(rng)
    i_c = rot @ np.diag(eig) @ rot.T
    com = np.asarray(obj.com, dtype=float) + rng.normal(scale=0.05, size=3)
    return np.array(
        [
            obj.mass * rng.uniform(0.5, 1.5),
            *com,
            i_c[0, 0],
            i_c[1, 1],
            i_c[2, 2],
            i_c[0, 1],
            i_c[0, 2],
            i_c[1, 2],
        ]
    )


def _model_function(model, name: str):
    """The CasADi Function of a manifest function name (system or per-arm)."""
    if name.startswith("arm") and name[3].isdigit() and "_" in name:
        i, kernel = name[3:].split("_", 1)
        split = model.arm_split[int(i)]
        if kernel in split:
            return split[kernel], int(i)
        return model.arm_type[int(i)].model.__getattribute__(kernel), int(i)
    return getattr(model, name), None


def arm_inputs(fn, x: dict, arm: int, s: slice, rng: np.random.Generator) -> list:
    """Arm ``arm``'s inputs of a per-arm function: its slices of the state, its step terms,
    the others N(0, 1)."""
    own = {
        "q": x["theta"][s],
        "qd": x["dtheta"][s],
        "sigma": x["sigma"][s],
        "f_h": x["f_h"][6 * arm : 6 * arm + 6],
        "terms": x["arm_terms"][arm] if "arm_terms" in x else None,
        "damping": x["damping"],
    }
    return [
        own[a["name"]] if own.get(a["name"]) is not None else rng.normal(size=a["shape"])
        for a in fn.inputs
    ]


def _as_numpy(v, spec) -> np.ndarray:
    a = np.array(v, dtype=float)
    return a.reshape(spec["shape"], order="F") if spec["shape"][1] > 1 else a.ravel()


def agreement(
    lib: GeneratedModel, model, samples: int = 200, seed: int = 0, spread: float = 0.3
) -> dict[str, float]:
    """Worst relative difference, per function and output, between the compiled C and the
    CasADi model (a ``SymbolicSystem`` of the same system) at random states."""
    rng = np.random.default_rng(seed)
    system = model.system
    worst: dict[str, float] = {}
    for _ in range(samples):
        x = sample_inputs(system, rng, spread, model)
        for name, fn in lib.functions.items():
            f, arm = _model_function(model, name)
            if arm is not None:
                args = arm_inputs(fn, x, arm, model.slices[arm], rng)
            else:
                args = [
                    x[a["name"]] if a["name"] in x else rng.normal(size=a["shape"])
                    for a in fn.inputs
                ]
            ref = f(*args)
            ref = [ref] if len(fn.outputs) == 1 else list(ref)
            got = getattr(lib, name)(*args)
            got = [got] if len(fn.outputs) == 1 else list(got)
            for spec, g, r_ in zip(fn.outputs, got, ref, strict=True):
                key = f"{name}.{spec['name']}"
                # floor 0: the C and the CasADi model evaluate one expression graph, so their
                # difference is round-off relative to each value, however small.
                e = relative_error(g, _as_numpy(r_, spec), floor=0.0)
                worst[key] = worse(worst.get(key, 0.0), e)
    return worst
