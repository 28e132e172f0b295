"""Benchmark the GLB export per category template: the numpy writer against trimesh's exporter.

Each measurement is a fresh interpreter that reads the placed assembly from JSON, then times,
separately, the imports the writer needs (``import ms``: numpy, manifold3d, prompt2craft's export
module and its kernel for both; ``trimesh`` and its glTF exporter too for the baseline) and the
export itself (``export ms``: holes cut by the manifold kernel, file written; no import left in
it), as ``prompt2craft generate`` pays both once per run for ``craft.glb``. The ratio compares the
exports alone; the imports are reported next to them, and the sums. Two starting points:

- ``cold``: nothing but the assembly loaded (numpy and manifold3d count as imports);
- ``warm``: numpy and manifold3d already imported before the timing, as after the validation
  of ``generate``.

The baseline is ``trimesh_glb_bytes``: the scene built the way ``export_assembly`` built it before
it wrote glTF itself (``trimesh.Scene`` + ``trimesh.exchange.gltf.export_glb``), measured in the
same run. Prints median milliseconds and the ratios trimesh / numpy (export alone, and imports
plus export), and checks that both files hold the same binary buffer (the same float32 vertices
and uint32 triangles).

Run: python benchmarks/export.py [--runs N] [--category NAME ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from prompt2craft.model.assembly import Assembly

HERE = Path(__file__).resolve().parent

_CHILD = """
import json, sys, time
from pathlib import Path
from prompt2craft.model.assembly import Assembly

source, target, writer, mode = sys.argv[1:5]
assembly = Assembly.model_validate_json(Path(source).read_text("utf-8"))
if mode == "warm":
    import manifold3d, numpy
start = time.perf_counter()
import manifold3d, numpy
from prompt2craft.files import write_atomic
from prompt2craft.pipeline.export import export_assembly
from prompt2craft.stages.position import manifold_kernel, shapes
from prompt2craft.stages.position.kernel import get_kernel
from prompt2craft import versions
if writer == "trimesh":
    import trimesh, trimesh.exchange.gltf, trimesh.visual.material
    sys.path.insert(0, {here!r})
    import export as bench
imported = time.perf_counter()
if writer == "numpy":
    export_assembly(assembly, target)
else:
    write_atomic({{Path(target): bench.trimesh_glb_bytes(assembly)}})
done = time.perf_counter()
print(json.dumps({{
    "import_ms": (imported - start) * 1000, "ms": (done - imported) * 1000,
    "trimesh": "trimesh" in sys.modules,
}}))
"""


def trimesh_glb_bytes(assembly: Assembly, kernel: Any = "manifold", units: str = "m") -> bytes:
    """The GLB as ``export_assembly`` wrote it through trimesh (the baseline; imports trimesh)."""
    import trimesh
    from trimesh.exchange.gltf import export_glb
    from trimesh.visual.material import PBRMaterial

    from prompt2craft.pipeline import export
    from prompt2craft.stages.position.kernel import get_kernel

    solver = get_kernel(kernel)
    transform = export.file_transform("glb", units)  # type: ignore[arg-type]
    colors = export.part_colors(assembly)
    names = export._material_names(assembly)
    materials: dict[str, PBRMaterial] = {}
    scene = trimesh.Scene()
    scene.metadata.update(export._scene_extras(assembly, units, "y_up"))  # type: ignore[arg-type]
    for part in assembly:
        mesh = solver.part_mesh(part).copy()
        mesh.apply_transform(transform)
        name = names[part.name]
        if name not in materials:
            linear = [export._srgb_to_linear(channel) for channel in colors[part.name]]
            materials[name] = PBRMaterial(
                name=name, baseColorFactor=[*linear, 1.0], metallicFactor=0.0, roughnessFactor=0.7
            )
        mesh.visual = trimesh.visual.TextureVisuals(material=materials[name])
        scene.add_geometry(
            mesh, node_name=part.name, geom_name=part.name, metadata=export._part_extras(part)
        )
    generator = f"{scene.metadata['generator']} (trimesh)"

    def name_generator(tree: dict[str, Any]) -> None:
        tree["asset"]["generator"] = generator

    return bytes(export_glb(scene, include_normals=False, tree_postprocessor=name_generator))


def glb_chunks(data: bytes) -> tuple[dict[str, Any], bytes]:
    """A GLB's JSON and BIN chunks."""
    json_length = struct.unpack_from("<I", data, 12)[0]
    tree = json.loads(data[20 : 20 + json_length])
    start = 20 + json_length
    if start >= len(data):
        return tree, b""
    bin_length = struct.unpack_from("<I", data, start)[0]
    return tree, data[start + 8 : start + 8 + bin_length]


def run_child(
    source: Path, target: Path, writer: str, mode: str
) -> tuple[float, float, float, bool]:
    """(export ms, import ms inside the child, process wall ms, trimesh imported) of one fresh
    interpreter."""
    code = _CHILD.format(here=str(HERE))
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code, str(source), str(target), writer, mode],
        capture_output=True,
        text=True,
        check=True,
    )
    wall = (time.perf_counter() - start) * 1000
    result = json.loads(out.stdout.strip().splitlines()[-1])
    return result["ms"], result["import_ms"], wall, result["trimesh"]


def main(argv: list[str] | None = None) -> int:
    """Measure every category; exit 1 if the numpy writer imports trimesh or the buffers differ."""
    from prompt2craft.model.category import categories, get_category
    from prompt2craft.stages.position.placement import place

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-n", "--runs", type=int, default=3, help="fresh interpreters per cell")
    parser.add_argument("--category", action="append", help="only these categories")
    args = parser.parse_args(argv)
    names = args.category or categories.names()

    failures = 0
    totals: dict[tuple[str, str], list[float]] = {}
    imports: dict[tuple[str, str], list[float]] = {}
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        print(
            f"median of {args.runs} fresh interpreters; export ms = the export alone, import ms "
            f"= the imports the writer needs (timed apart, in the child); ratio = trimesh / "
            f"numpy export ms"
        )
        print(
            f"{'category':<12} {'parts':>5} {'mode':<5} {'numpy ms':>9} {'trimesh ms':>11} "
            f"{'ratio':>6} {'numpy imp':>10} {'trimesh imp':>12} {'numpy wall':>11} "
            f"{'trimesh wall':>13}  same BIN"
        )
        for name in names:
            assembly = place(get_category(name).template).assembly
            assert assembly is not None, f"{name}: the template does not place"
            source = root / f"{name}.json"
            source.write_text(assembly.to_json(), "utf-8")
            for mode in ("cold", "warm"):
                cells: dict[str, tuple[float, float, float]] = {}
                for writer in ("numpy", "trimesh"):
                    target = root / f"{name}_{writer}.glb"
                    runs = [run_child(source, target, writer, mode) for _ in range(args.runs)]
                    if writer == "numpy" and any(imported for *_, imported in runs):
                        print(f"{name}: the numpy writer imported trimesh", file=sys.stderr)
                        failures += 1
                    cells[writer] = (
                        statistics.median(ms for ms, _, _, _ in runs),
                        statistics.median(imp for _, imp, _, _ in runs),
                        statistics.median(wall for _, _, wall, _ in runs),
                    )
                    totals.setdefault((mode, writer), []).append(cells[writer][0])
                    imports.setdefault((mode, writer), []).append(cells[writer][1])
                ours = glb_chunks((root / f"{name}_numpy.glb").read_bytes())[1]
                theirs = glb_chunks((root / f"{name}_trimesh.glb").read_bytes())[1]
                same = ours == theirs
                failures += not same
                (fast, fast_imp, fast_wall) = cells["numpy"]
                (slow, slow_imp, slow_wall) = cells["trimesh"]
                print(
                    f"{name:<12} {len(assembly):>5} {mode:<5} {fast:>9.1f} {slow:>11.1f} "
                    f"{slow / fast:>6.1f} {fast_imp:>10.1f} {slow_imp:>12.1f} {fast_wall:>11.1f} "
                    f"{slow_wall:>13.1f}  {'yes' if same else 'NO'}"
                )
        for mode in ("cold", "warm"):
            fast = statistics.median(totals[mode, "numpy"])
            slow = statistics.median(totals[mode, "trimesh"])
            fast_imp = statistics.median(imports[mode, "numpy"])
            slow_imp = statistics.median(imports[mode, "trimesh"])
            print(
                f"median over categories, {mode}: export numpy {fast:.1f} ms, trimesh "
                f"{slow:.1f} ms, ratio {slow / fast:.1f}; imports numpy {fast_imp:.1f} ms, "
                f"trimesh {slow_imp:.1f} ms; imports + export numpy {fast + fast_imp:.1f} ms, "
                f"trimesh {slow + slow_imp:.1f} ms, ratio "
                f"{(slow + slow_imp) / (fast + fast_imp):.1f}"
            )
    return 1 if failures else 0


if __name__ == "__main__":
    from timing import run_recorded  # here: tests import this file for trimesh_glb_bytes

    raise SystemExit(run_recorded(main))
