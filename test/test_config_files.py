"""The one reader of config/ files (robogesture.config_files) and the project's paths (robogesture.paths)."""

from __future__ import annotations

from pathlib import Path

import pytest

from robogesture import paths
from robogesture.audio.tokenizer import DEFAULT_CONFIG, load_config
from robogesture.config_files import deep_merge, read_document, read_mapping, read_yaml, ros_parameters


class OddError(ValueError):
    pass


def test_read_mapping_names_the_file_in_every_error(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert read_mapping(empty) == ({}, empty)
    listed = tmp_path / "list.yaml"
    listed.write_text("- a\n- b\n")
    assert read_yaml(listed)[0] == ["a", "b"]
    with pytest.raises(OddError, match=r"list\.yaml: expected a mapping"):
        read_mapping(listed, error=OddError)
    broken = tmp_path / "broken.yaml"
    broken.write_text("a: [1, 2\n")
    with pytest.raises(OddError, match=r"broken\.yaml is not valid YAML"):
        read_mapping(broken, error=OddError)
    with pytest.raises(OddError, match=r"cannot read .*missing\.yaml"):
        read_mapping(tmp_path / "missing.yaml", error=OddError)
    doc, path = read_mapping(None, "graph.yaml")
    assert path == paths.config_dir() / "graph.yaml" and "profiles" in doc


def test_read_document_reads_json_as_json_and_anything_else_as_yaml(tmp_path, monkeypatch):
    meta = tmp_path / "meta.json"
    meta.write_text('{"classes": {"names": ["none", "wave"]}, "tab":\t"\\t"}')  # a tab: JSON, not YAML
    assert read_document(meta) == ({"classes": {"names": ["none", "wave"]}, "tab": "\t"}, meta)
    names = tmp_path / "names.yml"
    names.write_text("[none, wave]\n")
    assert read_document(str(names)) == (["none", "wave"], names)
    meta.write_text("{'single': 'quotes'}")
    with pytest.raises(OddError, match=r"meta\.json is not valid JSON"):
        read_document(meta, OddError)
    names.write_text("[none, wave\n")
    with pytest.raises(OddError, match=r"names\.yml is not valid YAML"):
        read_document(names, OddError)
    with pytest.raises(ValueError, match=r"cannot read .*missing\.json"):
        read_document(tmp_path / "missing.json")
    monkeypatch.setenv("HOME", str(tmp_path))  # a parameter's "~" is the user's home
    (tmp_path / "list.yaml").write_text("- a\n")
    assert read_document("~/list.yaml") == (["a"], tmp_path / "list.yaml")


def test_ros_parameters_section(tmp_path):
    f = tmp_path / "node.yaml"
    f.write_text("talker:\n  ros__parameters:\n    rate: 2.5\n    nested: {a: 1}\n")
    assert ros_parameters("talker", f) == ({"rate": 2.5, "nested": {"a": 1}}, f)
    with pytest.raises(ValueError, match="no 'other: ros__parameters:' mapping"):
        ros_parameters("other", f)
    section, source = ros_parameters("listener")  # config/listener.yaml
    assert source.name == "listener.yaml" and "cpu_threads" in section


def test_deep_merge_and_the_tokenizer_config_over_its_defaults(tmp_path):
    base = {"a": {"x": 1, "y": {"z": 2}}, "b": [1]}
    merged = deep_merge(base, {"a": {"y": {"w": 3}}, "b": [2]})
    assert merged == {"a": {"x": 1, "y": {"z": 2, "w": 3}}, "b": [2]} and base["a"]["y"] == {"z": 2}
    f = tmp_path / "tok.yaml"
    f.write_text("backend: whisper_rvq\nwhisper_rvq:\n  threads: 2\n")
    cfg = load_config(f)
    assert cfg["backend"] == "whisper_rvq" and cfg["whisper_rvq"] == {**DEFAULT_CONFIG["whisper_rvq"], "threads": 2}
    assert cfg["rvq_mel"] == DEFAULT_CONFIG["rvq_mel"]
    with pytest.raises(ValueError, match="not one of"):
        load_config({"backend": "encodec"})


def test_paths_resolve_and_the_data_folder(monkeypatch, tmp_path):
    root = paths.project_root()
    assert paths.resolve("models/tokenizer_rvq") == root / "models" / "tokenizer_rvq"
    assert paths.resolve(tmp_path) == tmp_path
    monkeypatch.setenv("RG_TEST_DIR", str(tmp_path))
    assert paths.resolve("$RG_TEST_DIR/x") == tmp_path / "x"
    assert paths.resolve("~/x") == Path.home() / "x"
    monkeypatch.setenv("ROBOGESTURE_DATA", str(tmp_path / "data"))
    assert paths.data_dir() == tmp_path / "data"
    monkeypatch.delenv("ROBOGESTURE_DATA")
    assert paths.data_dir() == Path.home() / ".cache" / "robogesture"
