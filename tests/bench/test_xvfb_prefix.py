"""app/bench/xvfb_prefix.py: an Xvfb run from unpacked packages (the GPU machine's GLX window)."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from app.bench import xvfb_prefix
from app.bench.xvfb_prefix import PrefixError, make_prefix, patch_xkb_bin_directory

XKB_PAIR = b"\x00/usr/bin\x00/usr/share/X11/xkb\x00"


def test_patch_empties_only_the_xkb_binary_directory():
    blob = b"ELF..\x00/usr/bin\x00other\x00" + XKB_PAIR + b"\x00/usr/bin/xkbcomp\x00tail"
    out = patch_xkb_bin_directory(blob)
    assert len(out) == len(blob)
    at = blob.index(XKB_PAIR) + 1
    assert out[at:at + 9] == b"\x00" * 9  # "/usr/bin" and its NUL: the empty string
    assert out[:at] == blob[:at] and out[at + 9:] == blob[at + 9:]  # the other "/usr/bin"s as they were


@pytest.mark.parametrize("blob", [b"no directories here", XKB_PAIR + b"x" + XKB_PAIR])
def test_patch_refuses_an_unknown_layout(blob):
    with pytest.raises(PrefixError, match="found [02]"):
        patch_xkb_bin_directory(blob)


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="no Xvfb: `apt-get install -y xvfb xauth`")
def test_the_installed_xvfb_has_the_layout_the_patch_expects():
    """The packages carried to the GPU machine are Debian's, as CI installs: the same layout."""
    blob = Path(shutil.which("Xvfb")).resolve().read_bytes()
    out = patch_xkb_bin_directory(blob)
    assert sum(a != b for a, b in zip(blob, out)) == len("/usr/bin")


def _fake_prefix(root: Path) -> Path:
    lib = root / "usr/lib/x86_64-linux-gnu"
    (lib / "dri").mkdir(parents=True)
    (root / "usr/bin").mkdir(parents=True)
    (root / "usr/share/X11/xkb").mkdir(parents=True)
    (root / "usr/bin/Xvfb").write_bytes(b"ELF" + XKB_PAIR)
    (root / "usr/bin/xkbcomp").write_bytes(b"ELF")
    (lib / "dri/swrast_dri.so").write_bytes(b"ELF")
    for name in ("libX11.so.6.4.0", "libxcb-glx.so.0.0.0", "libLLVM-15.so.1", "libexpat.so.1.8.10"):
        (lib / name).write_bytes(b"ELF")
    for link, target in (("libX11.so.6", "libX11.so.6.4.0"), ("libxcb-glx.so.0", "libxcb-glx.so.0.0.0"),
                         ("libexpat.so.1", "libexpat.so.1.8.10")):
        (lib / link).symlink_to(target)
    return root


def test_make_prefix_writes_the_wrapper_the_patched_server_and_only_x_client_libraries(tmp_path):
    root = _fake_prefix(tmp_path / "xroot")
    lines = make_prefix(root)
    assert len(lines) == 2
    assert (root / "Xvfb.bin").read_bytes() == b"ELF\x00" + b"\x00" * 9 + b"/usr/share/X11/xkb\x00"
    wrapper = (root / "Xvfb").read_text()
    assert (root / "Xvfb").stat().st_mode & 0o111
    assert "unset __GLX_VENDOR_LIBRARY_NAME" in wrapper and 'LIBGL_DRIVERS_PATH="$R/usr/lib/x86_64-linux-gnu/dri"' in wrapper
    assert wrapper.rstrip().endswith('exec "$R/Xvfb.bin" -xkbdir "$R/usr/share/X11/xkb" "$@"')
    links = sorted(p.name for p in (root / "client-lib").iterdir())
    assert links == ["libX11.so.6", "libxcb-glx.so.0"]  # not LLVM, not expat: the machine's own stay
    assert (root / "client-lib/libX11.so.6").resolve() == (root / "usr/lib/x86_64-linux-gnu/libX11.so.6.4.0").resolve()
    make_prefix(root)  # again: the links are remade, not refused
    assert sorted(p.name for p in (root / "client-lib").iterdir()) == links


def test_a_prefix_without_its_parts_is_refused_with_exit_code_2(tmp_path, capsys):
    root = _fake_prefix(tmp_path / "xroot")
    (root / "usr/bin/xkbcomp").unlink()
    assert xvfb_prefix.main([str(root)]) == 2
    err = capsys.readouterr().err
    assert "lacks usr/bin/xkbcomp" in err and "Traceback" not in err
    assert xvfb_prefix.main([str(tmp_path / "none")]) == 2
    assert "no Xvfb in the prefix" in capsys.readouterr().err
