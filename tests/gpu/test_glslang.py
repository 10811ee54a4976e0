"""Every program psmlab builds passes the Khronos reference compiler, glslangValidator, as well
as Mesa's: llvmpipe is the only GLSL compiler the tests otherwise see, and what it accepts is not
what the spec allows (nor what NVIDIA's compiler accepts). The programs are the final sources,
defines and includes expanded (app/gpu/programs.py), of every frame variant of
test_frame_hazards.py with every debug view, and of every compute variant of
test_barrier_flow.py (the bench probes among them); raster programs are linked (-l), so that
stage interfaces are checked too. The first tests show the check failing where it should.

glslangValidator comes from Debian's glslang-tools (.ci/run installs it); without it these tests
skip, except under CI, where they fail."""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from app.gpu.programs import GLSL_VERSION, ShaderLibrary
from frame_bytes import frame_bytes
from test_barrier_flow import VARIANTS as COMPUTE_VARIANTS
from test_frame_hazards import VARIANTS as FRAME_VARIANTS

VALIDATOR = shutil.which("glslangValidator")
if VALIDATOR is None and os.environ.get("CI"):
    raise RuntimeError("glslangValidator is missing: .ci/run installs Debian's glslang-tools")
pytestmark = pytest.mark.skipif(VALIDATOR is None, reason="glslangValidator not installed (apt-get install glslang-tools)")

EXTENSION = {"vertex": "vert", "geometry": "geom", "fragment": "frag", "compute": "comp"}
_CHECKED: set = set()  # programs already validated by an earlier variant


def validate(stages: dict) -> str:
    """glslangValidator's complaints about one program ({stage: final source}); '' when clean."""
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for stage, text in stages.items():
            path = Path(tmp) / f"program.{EXTENSION[stage]}"
            path.write_text(text, encoding="utf-8")
            files.append(str(path))
        args = [VALIDATOR, *(["-l"] if len(files) > 1 else []), *files]
        result = subprocess.run(args, capture_output=True, text=True, timeout=60)
    return "" if result.returncode == 0 else (result.stdout + result.stderr).strip()


def _program_sources(library: ShaderLibrary, spec: dict) -> dict:
    return {stage: library.expand(spec[stage], spec.get("defines"), spec.get("includes")).text
            for stage in EXTENSION if spec.get(stage)}


def _new(stages: dict) -> bool:
    key = hashlib.sha1("\0".join(f"{k}\0{v}" for k, v in stages.items()).encode()).hexdigest()
    if key in _CHECKED:
        return False
    _CHECKED.add(key)
    return True


FRAG_OUT = GLSL_VERSION + "\nlayout(location = 0) out vec4 o_color;\n"
FRAG_IN = FRAG_OUT + "in vec2 v_a;\nvoid main() { o_color = vec4(v_a, 0, 1); }"


def _vertex(out_type: str) -> str:
    return GLSL_VERSION + f"\nout {out_type} v_a;\nvoid main() {{ v_a = {out_type}(1); gl_Position = vec4(0); }}"


@pytest.mark.parametrize("stages, complaint", [
    ({"fragment": FRAG_OUT + "void main() { o_color = vec4(undeclared); }"}, "undeclared"),
    ({"compute": GLSL_VERSION + "\nlayout(local_size_x = 64) in;\nvoid main() { barrier() }"}, "syntax error"),
    ({"vertex": _vertex("vec3"), "fragment": FRAG_IN}, "v_a"),  # stage interfaces of two types: a link error
])
def test_the_validator_reports_what_the_spec_forbids(stages, complaint):
    log = validate(stages)
    assert log, "the validator accepted a program the spec rejects"
    assert complaint in log


def test_the_validator_accepts_a_conforming_program():
    assert validate({"vertex": _vertex("vec2"), "fragment": FRAG_IN}) == ""


@pytest.mark.parametrize("variant", list(FRAME_VARIANTS))
def test_every_program_a_frame_builds_passes_the_reference_compiler(ctx, default_scene, variant):
    programs = []
    frame_bytes(ctx, default_scene, variant, inspect=lambda library: programs.extend(
        (h.spec, _program_sources(library, h.spec)) for h in library.handles.values()))
    assert programs
    failures = [f"{spec}:\n{log}" for spec, stages in programs if _new(stages) and (log := validate(stages))]
    assert failures == [], "\n\n".join(failures)


def test_every_compute_variant_passes_the_reference_compiler():
    library = ShaderLibrary(None)  # expansion only: no GL
    failures = []
    for path, defines, includes in COMPUTE_VARIANTS:
        stages = {"compute": library.expand(path, defines, includes).text}
        if _new(stages) and (log := validate(stages)):
            failures.append(f"{path} {defines} {includes}:\n{log}")
    assert len(COMPUTE_VARIANTS) > 100
    assert failures == [], "\n\n".join(failures)
