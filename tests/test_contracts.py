"""The contracts read as data: the engine's one metric-key table and one method-capability
table, and every reader of them (the binding's metric dicts, the report, the viewer's page,
the batch summary, the CLI) agreeing with them and with what the methods do."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph import _core
from intrimorph.batching import SUMMARISED_METRICS, SUMMARY_COLUMNS
from intrimorph.computed import METRIC, METRIC_KEYS, TIME_KEY, compute_morph
from intrimorph.examples import GENERAL_EXAMPLES
from intrimorph.morph import CAPABILITIES, MethodCapabilities, methods_with
from intrimorph.report import CSV_KEYS, METRICS

TIMES = np.array([0.0, 0.3, 0.6, 1.0])
VIEWER_SOURCES = Path(__file__).resolve().parents[1] / "viewer" / "src"


def octahedra_morph(method: str, **options: object) -> im.Morph:
    """The pair on which every method applies and every option of a method shows."""
    example = im.load_example("octahedra")
    return im.Morph(example.a, example.b, method=method, **options)  # type: ignore[arg-type]


def test_metric_table_is_well_formed() -> None:
    keys = [entry.key for entry in METRIC_KEYS]
    assert len(keys) == len(set(keys))
    assert [e.key for e in METRIC_KEYS if e.role == "time"] == [TIME_KEY] == [keys[0]]
    for entry in METRIC_KEYS:
        assert entry.description and entry.unit
        assert entry.role in ("time", "compared", "reference", "flag")
        assert entry.worst in ("largest", "furthest_from_one", "unranked")


def test_every_key_the_binding_produces_is_in_the_table_and_every_table_key_is_produced() -> None:
    produced: set[str] = set()
    for method in im.METHODS:
        morph = octahedra_morph(method)
        rows = morph.metrics(TIMES, morph.frames(TIMES), self_intersections=True, closure=True)
        for row in rows:
            assert set(row) <= set(METRIC), f"{method}: {set(row) - set(METRIC)}"
            produced |= set(row)
    assert produced == set(METRIC)


def test_without_the_optional_measures_their_keys_are_absent() -> None:
    morph = octahedra_morph("intrinsic")
    (row,) = morph.metrics(TIMES[1:2], morph.frames(TIMES[1:2]))
    assert "self_intersections" not in row and "closure_normal_mean" not in row
    assert set(row) <= set(METRIC)


def test_report_and_batch_read_the_table() -> None:
    assert list(METRICS) == [e.key for e in METRIC_KEYS if e.role == "compared"]
    for key, (description, worst) in METRICS.items():
        assert (description, worst) == (METRIC[key].description, METRIC[key].worst)
    assert CSV_KEYS[0] == TIME_KEY and set(CSV_KEYS) == {
        e.key for e in METRIC_KEYS if e.role != "flag"
    }
    for key, reductions in SUMMARISED_METRICS.items():
        assert key in METRIC
        assert all(f"{key}_{reduction}" in SUMMARY_COLUMNS for reduction in reductions)


def test_viewer_page_names_its_metrics_from_the_table() -> None:
    from intrimorph.viewer import SHOWN_METRICS, viewer_document

    computed = compute_morph(octahedra_morph("linear"), TIMES, self_intersections=True)
    meta, _ = viewer_document([computed], title="octahedra")
    assert meta["plotted"] == [[key, METRIC[key].description] for key in SHOWN_METRICS]
    assert set(meta["methods"][0]["metrics"][0]) == {TIME_KEY, *SHOWN_METRICS}
    json.dumps(meta, allow_nan=False)
    # The viewer's script takes the keys from the page: it spells none of them.
    for source in VIEWER_SOURCES.glob("*.js"):
        text = source.read_text(encoding="utf-8")
        spelled = {
            key for key in METRIC if key != TIME_KEY and re.search(rf"[\"']{key}[\"']", text)
        }
        assert not spelled, f"{source.name} spells {spelled}"


def test_capability_table_covers_every_method_in_order() -> None:
    assert tuple(CAPABILITIES) == im.METHODS
    assert [name for name, _ in _core.method_capabilities()] == list(im.METHODS)
    assert all(isinstance(c, MethodCapabilities) for c in CAPABILITIES.values())
    with pytest.raises(ValueError, match="unknown capability"):
        methods_with("teleport")


@pytest.mark.parametrize("name", list(GENERAL_EXAMPLES))
def test_general_correspondence_capability_matches_behaviour(name: str) -> None:
    correspondence = GENERAL_EXAMPLES[name]().correspondence()
    for method, capabilities in CAPABILITIES.items():
        if capabilities.general_correspondence:
            morph = im.Morph.general(correspondence, method=method)
            assert morph.frames(TIMES).shape[0] == len(TIMES)
        else:
            with pytest.raises(im.MethodNotApplicableError):
                im.Morph.general(correspondence, method=method)


@pytest.mark.parametrize("method", im.METHODS)
def test_option_capabilities_match_behaviour(method: str) -> None:
    """An option a method is said to take changes its in-betweens; one it is said not to
    take leaves them as they are, to the bit."""
    capabilities = CAPABILITIES[method]
    inner = TIMES[1:-1]
    plain = octahedra_morph(method).frames(inner)
    for option, value in (("refine", 2), ("volume", "none"), ("normals", "thesis")):
        changed = octahedra_morph(method, **{option: value}).frames(inner)
        assert (not np.array_equal(changed, plain)) == getattr(capabilities, option), option


@pytest.mark.parametrize("method", im.METHODS)
def test_closure_and_defect_capabilities_match_the_metrics(method: str) -> None:
    capabilities = CAPABILITIES[method]
    morph = octahedra_morph(method)
    (row,) = morph.metrics(TIMES[1:2], morph.frames(TIMES[1:2]), closure=True)
    assert (row["closure_normal_mean"] is not None) == capabilities.closure
    assert (row["vertex_defect_mean"] is not None) == capabilities.defects
    # By default only the methods with defects are measured for them (thesis Fig. 5.7).
    (default,) = compute_morph(morph, TIMES[1:2]).metrics
    assert ("vertex_defect_mean" in default) == capabilities.defects


def test_cli_help_names_the_methods_of_each_option() -> None:
    import argparse

    from intrimorph.cli.common import method_options

    parser = argparse.ArgumentParser()
    method_options(parser)
    helps = {action.dest: action.help or "" for action in parser._actions}
    for option in ("refine", "volume", "normals"):
        assert helps[option].startswith(", ".join(methods_with(option)) + ":")
