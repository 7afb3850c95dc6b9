"""`render` writes the picture format its file name says: PNG, SVG or PDF."""

from inspectlang.cli import main


def test_render_writes_svg_and_pdf_and_refuses_other_names(tmp_path, capsys):
    for suffix, magic in ((".svg", b"<?xml"), (".pdf", b"%PDF"), (".PNG", b"\x89PNG")):
        picture = tmp_path / f"rig{suffix}"
        assert main(["render", "default", "-o", str(picture)]) == 0
        assert picture.read_bytes().startswith(magic)
    assert main(["render", "default", "-o", str(tmp_path / "rig.jpg")]) == 2
    assert "-o writes a picture: name it .png, .svg or .pdf" in capsys.readouterr().err
