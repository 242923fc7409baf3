"""``wecviz bench`` machinery: registry, docs section writer, machine description, CLI errors."""

from wecviz import bench
from wecviz.cli import main


def test_registry_and_table():
    assert "hydro" in bench.SECTIONS and bench.SECTIONS["hydro"].title == "Hydrodynamics (MS)"
    table = bench.format_table({"x": {"rows": [{"name": "t", "value": 1.5, "unit": "s", "note": "n"}]}})
    assert "1.5" in table and "t" in table


def test_machine_description():
    info = bench.machine()
    assert info["nproc"] >= 1 and info["ram_gib"] > 0
    assert {"cpu", "python", "numpy", "load_1min", "date_utc"} <= set(info)


def test_write_docs_replaces_only_its_section(tmp_path):
    path = tmp_path / "benchmarks.md"
    path.write_text("# Benchmarks\n\n## Other\n\nkeep me\n\n## Hydrodynamics (MS)\n\nold numbers\n\n## Last\n\nx\n")
    sec = bench.SECTIONS["hydro"]
    info = bench.machine()
    body = bench.section_markdown(sec, {"rows": [{"name": "a", "value": 0.5, "unit": "s", "note": ""}]}, info)
    bench.write_docs(path, sec, body)
    text = path.read_text()
    assert "keep me" in text and "## Last" in text and "old numbers" not in text
    assert text.count("## Hydrodynamics (MS)") == 1 and "| a | 0.5 | s |" in text
    bench.write_docs(path, sec, body)  # idempotent
    assert path.read_text() == text


def test_unknown_section_exits_2(capsys):
    assert main(["bench", "no-such-section"]) == 2
    assert "SECTION" in capsys.readouterr().err


def test_quick_is_never_written_to_the_docs(capsys):
    assert main(["bench", "hydro", "--quick", "--write-docs"]) == 2
    assert "--quick" in capsys.readouterr().err


def test_against_is_for_the_browser_section_only(capsys):
    assert main(["bench", "hydro", "--against", "/tmp/elsewhere"]) == 2
    assert "--against" in capsys.readouterr().err


def test_sections_and_docs_path():
    assert list(bench.SECTIONS) == ["hydro", "surrogate", "evaluate", "optimize", "dashboard", "browser", "scaling"]
    titles = {s.title for s in bench.SECTIONS.values()}
    headings = {line[3:] for line in bench.DOCS_PATH.read_text().splitlines() if line.startswith("## ")}
    assert titles <= headings  # --write-docs rewrites the existing sections, never appends new ones
