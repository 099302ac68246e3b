"""What-if sweeps: the grid, the [sweep] table, the runner and the command line.

The grid and runner tests inject ``batch_tasks.digest_task``; the slow test runs real studies
and checks the physics: more friction never makes p larger for the same layouts.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import batch_tasks
import numpy as np
import pandas as pd
import pytest
from configs import GRASP

from fixturekit import cli
from fixturekit.config import StudyConfig, parse_sets
from fixturekit.errors import ConfigError
from fixturekit.runs.sweep import read_sweep_table, run_sweep, sweep_grid

ROOT = Path(__file__).resolve().parents[1]


def test_grid_is_the_cartesian_product_in_order():
    base = GRASP.replace(seed=3)
    variants = sweep_grid(base, {"mu": ["0.2", "0.5"], "contacts": ["4", "5", "6"]})
    assert [tuple(p.values()) for p, _ in variants] == [(0.2, 4), (0.2, 5), (0.2, 6), (0.5, 4), (0.5, 5), (0.5, 6)]
    for params, cfg in variants:
        assert cfg.mu == params["mu"] and cfg.contacts == params["contacts"] and cfg.seed == 3
        assert isinstance(cfg.contacts, int) and isinstance(cfg.mu, float)


def test_values_are_parsed_with_the_fields_type():
    (_, cfg), = sweep_grid(None, {"fixel.tip_radius": ["none"], "access.baseplate": ["true"],
                                      "fixel.kind": ["clamp"], "keep_free": ["+z;3"], "max_layouts": ["500"]})
    assert cfg.fixel.tip_radius is None and cfg.access.baseplate is True and cfg.fixel.kind == "clamp"
    assert cfg.candidates.keep_free == ("+z", "3") and cfg.search.max_layouts == 500
    (_, cfg), = sweep_grid(None, {"fixel.tip_radius": ["1.5"]})
    assert cfg.fixel.tip_radius == 1.5
    # TOML / Python values: an int where a float is wanted is fine
    (_, cfg), = sweep_grid(None, {"mu": [1]})
    assert cfg.mu == 1.0 and isinstance(cfg.mu, float)


@pytest.mark.parametrize("grid, message", [
    ({}, "no parameters"),
    ({"friction": ["0.2"]}, "unknown configuration field 'friction'"),
    ({"mu": ["abc"]}, "mu='abc' is not a number"),
    ({"mu": ["5"]}, "mu"),
    ({"contacts": ["4.5"]}, "contacts='4.5' is not an integer"),
    ({"contacts": []}, "contacts has no values"),
    ({"mu": ["0.2", "0.20"]}, "twice"),
    ({"access.baseplate": ["maybe"]}, "true or false"),
    ({"fixel.kind": ["anvil"]}, "fixel.kind"),
    ({"mu": "0.2"}, "must be a list"),
    ({"contacts": ["none"]}, "contacts='none' is not an integer"),
])
def test_bad_names_and_values_are_config_errors_naming_them(grid, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        sweep_grid(None, grid)


def test_parse_sets():
    assert parse_sets(["mu=0.2,0.5", "fixel.tip_radius = 1, 2"]) == {"mu": ["0.2", "0.5"],
                                                                   "fixel.tip_radius": ["1", "2"]}
    for bad, message in (("mu", "expected NAME=V1"), ("=1,2", "expected NAME=V1"), ("mu=", "no empty"),
                         ("mu=0.2,,0.3", "no empty")):
        with pytest.raises(ConfigError, match=message):
            parse_sets([bad])
    with pytest.raises(ConfigError, match="twice"):
        parse_sets(["mu=0.1", "mu=0.2"])


def test_sweep_table_in_toml(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('mu = 0.4\n[fixel]\nkind = "rest"\n[sweep]\ncontacts = [4, 5]\n'
                    '"search.max_layouts" = [100]\n[sweep.fixel]\ntip_radius = [0.5, 1.0]\n')
    grid = read_sweep_table(path)
    assert grid == {"contacts": [4, 5], "search.max_layouts": [100], "fixel.tip_radius": [0.5, 1.0]}
    base = StudyConfig.from_toml(path)  # the [sweep] table is not a setting of the base
    variants = sweep_grid(base, grid)
    assert len(variants) == 4 and all(c.mu == 0.4 and c.fixel.kind == "rest" for _, c in variants)
    path.write_text("[sweep]\nmu = 0.3\n")
    with pytest.raises(ConfigError, match=r"sweep\.mu must be a list"):
        read_sweep_table(path)


def test_run_sweep_rows_folders_and_page(tmp_path):
    part = tmp_path / "block.stl"
    part.write_bytes(b"some part")
    out = tmp_path / "out"
    table = run_sweep(part, {"mu": [0.2, 0.5], "contacts": [4, 5]}, GRASP.replace(seed=1), out_dir=out,
                      workers=2, task=batch_tasks.digest_task)
    assert list(table.columns[:3]) == ["variant", "mu", "contacts"]
    assert list(zip(table["mu"], table["contacts"], strict=True)) == [(0.2, 4), (0.2, 5), (0.5, 4), (0.5, 5)]
    assert table["variant"].is_unique and (table["status"] == "ok").all()
    # the fake study's p is p0 / (1 + mu): checks that each variant ran with its own setting
    p0 = table["best_p"] * (1 + table["mu"])
    assert np.allclose(p0, p0[0])
    for r in table.itertuples():
        assert (out / r.report).is_file() and r.report.startswith(r.variant + "/")
    on_disk = pd.read_csv(out / "sweep.csv")
    assert list(on_disk["variant"]) == list(table["variant"])
    page = (out / "sweep.html").read_text()
    assert page.count("<svg") >= 2 and "best p against mu" in page and "best p against contacts" in page
    assert all(f'href="{r}"' in page for r in table["report"])
    again = run_sweep(part, {"mu": [0.2, 0.5, 0.8], "contacts": [4, 5]}, GRASP.replace(seed=1), out_dir=out,
                      workers=1, task=batch_tasks.digest_task)
    assert int((~again["cached"]).sum()) == 2  # only the new mu ran


def test_sweep_over_an_optional_field_and_a_text_field(tmp_path):
    part = tmp_path / "block.stl"
    part.write_bytes(b"some part")
    table = run_sweep(part, {"fixel.tip_radius": ["none", "0.5"], "fixel.kind": ["pin", "clamp"]},
                      out_dir=tmp_path / "out", workers=1, task=batch_tasks.digest_task)
    assert len(table) == 4 and table["variant"].is_unique
    assert table["fixel.tip_radius"].isna().sum() == 2 and list(table["fixel.kind"][:2]) == ["pin", "clamp"]
    page = (tmp_path / "out" / "sweep.html").read_text()
    assert "best p against fixel.tip_radius" in page and ">none<" in page


def test_run_sweep_without_output_folder(tmp_path):
    part = tmp_path / "block.stl"
    part.write_bytes(b"x")
    table = run_sweep(part, {"seed": [1, 2]}, workers=1, task=batch_tasks.digest_task)
    assert len(table) == 2 and (table["report"] == "").all()


def test_sweep_command_bad_input_exits_2(tmp_path, capsys):
    part = tmp_path / "a.stl"
    part.write_bytes(b"x")
    for argv, message in (([str(part), "--set", "friction=0.1"], "unknown configuration field 'friction'"),
                          ([str(part)], "no parameters"),
                          ([str(part), "--set", "mu=0.1,x"], "mu='x' is not a number"),
                          ([str(tmp_path / "none.stl"), "--set", "mu=0.1"], "no such file")):
        assert cli.main(["sweep", *argv, "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and "Traceback" not in err


def _layouts_by_contacts(folder: Path) -> pd.DataFrame:
    """layouts.csv indexed by the layout's contact points (so variants compare layout by layout)."""
    layouts = pd.read_csv(folder / "layouts.csv")
    contacts = pd.read_csv(folder / "contacts.csv")
    xyz = contacts[["x", "y", "z"]].round(6).astype(str).agg(",".join, axis=1)
    signature = xyz.groupby(contacts["layout_id"]).agg(lambda s: " ".join(sorted(s)))
    layouts = layouts.set_index("layout_id")
    layouts.index = signature.reindex(layouts.index).to_numpy()
    return layouts[~layouts.index.duplicated()]


@pytest.mark.slow
def test_more_friction_never_raises_p(realparts_dir, tmp_path):
    """mu = 0.2 and 0.5, 4 and 5 contacts on a real cube: four variants, p non-increasing in mu.

    The friction cones of mu = 0.5 contain those of 0.2 while the primitive wrenches' centroid
    stays the same, so for every layout p(0.5) <= p(0.2); the exhaustive search scores the same
    layouts in both, so the best p cannot rise either.
    """
    toml = tmp_path / "small.toml"
    # the fixture analysis (locating, clamping, placement) has nothing to do with p: off
    toml.write_text('[candidates]\nmax_per_face = 2\n[search]\nstrategy = "exhaustive"\n'
                    'refine_rounds = 0\nmax_seconds = 120.0\n[fixture]\nscheme = "free"\nanalysis_top = 0\n')
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # --workers 1: these second-long studies in the command's process (two spawned workers cost more)
    proc = subprocess.run([sys.executable, "-m", "fixturekit", "sweep", str(realparts_dir / "7_8ths_cube.stl"),
                           "--out", str(out), "--set", "mu=0.2,0.5", "--set", "contacts=4,5",
                           "--workers", "1", "--config", str(toml)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 4 and (table["status"] == "ok").all()
    for m in (4, 5):
        low, high = (table[(table["contacts"] == m) & (table["mu"] == mu)].iloc[0] for mu in (0.2, 0.5))
        assert high["best_p"] <= low["best_p"] + 1e-9
        a, b = _layouts_by_contacts(out / low["variant"]), _layouts_by_contacts(out / high["variant"])
        common = a.index.intersection(b.index)
        assert len(common) > 100
        pa, pb = a.loc[common, "p"], b.loc[common, "p"]
        both = pa.notna() & pb.notna()
        assert both.sum() > 0
        assert (pb[both] <= pa[both] * (1 + 1e-6) + 1e-9).all()
        # every layout that closes with mu = 0.2 still closes with mu = 0.5
        closed = a.loc[common, "force_closure"].astype(bool)
        assert b.loc[common, "force_closure"].astype(bool)[closed].all()
        assert math.isfinite(high["best_p"]) and high["best_p"] < 1
    page = (out / "sweep.html").read_text()
    assert page.count("<svg") >= 2 and "Best layouts side by side" in page


@pytest.mark.slow
def test_a_friction_sweep_is_monotone_by_warm_starts_and_reruns_nothing(realparts_dir, tmp_path):
    """With the default (local) search, even on a small budget, best p never rises with mu: each
    variant beaten by another is studied again seeded with the better variants' best layouts, which
    it re-scores under its own friction (a fixed layout's p never rises with mu). A rerun of the
    same sweep runs nothing again."""
    # without the warm starts this sweep's best p rises from mu 0.2 to 0.4 (0.25, 0.329, 0.237)
    # (no fixture analysis: it does not touch p or the ranking by p)
    config = GRASP.replace(units="in").replace(contacts=3, max_layouts=1000, starts=2, refine_top=2, analysis_top=0)
    grid = {"mu": [0.2, 0.4, 0.6]}
    # in this process (workers=1): two spawned workers cost more than these studies gain on them
    # (test_run_sweep_rows_folders_and_page runs a sweep on worker processes)
    table = run_sweep(realparts_dir / "angle_block.STL", grid, config, out_dir=tmp_path / "s", workers=1)
    assert (table["status"] == "ok").all()
    tie = config.ranking.p_tie
    best = np.maximum(table["best_p"].to_numpy(), tie)
    assert np.all(np.diff(best) <= 1e-12), table[["mu", "best_p"]]
    # the beaten variant was studied again from the others' best layouts
    seeded = [(pd.read_csv(tmp_path / "s" / v / "layouts.csv")["origin"] == "seed").any() for v in table["variant"]]
    assert any(seeded)
    # each variant's reported best is its own layout, scored under its own mu
    for _, row in table.iterrows():
        layouts = pd.read_csv(tmp_path / "s" / row["variant"] / "layouts.csv")
        # layouts.csv holds 6 significant digits (tables.FLOAT_DIGITS)
        assert layouts.loc[layouts["rank"] == 1, "p"].iloc[0] == pytest.approx(row["best_p"], rel=1e-5)
    again = run_sweep(realparts_dir / "angle_block.STL", grid, config, out_dir=tmp_path / "s", workers=1)
    assert again["cached"].all()
    np.testing.assert_array_equal(again["best_p"].to_numpy(), table["best_p"].to_numpy())


def test_sweep_page_names_the_scheme_and_explains_the_warm_starts(tmp_path, caplog):
    """A 3-2-1 sweep over mu: the page says "scheme 3-2-1" (not "contacts = 4"), and the variant
    that the other beats is studied again, which a "Warm starts" section and the log explain."""
    import logging

    part = tmp_path / "block.stl"
    part.write_bytes(b"some part")
    out = tmp_path / "out"
    config = StudyConfig().replace(**{"fixture.scheme": "3-2-1"})
    with caplog.at_level(logging.INFO, logger="fixturekit"):
        table = run_sweep(part, {"mu": [0.2, 0.5]}, config, out_dir=out, workers=1,
                          task=batch_tasks.seeding_digest_task)
    assert (table["status"] == "ok").all()
    page = (out / "sweep.html").read_text()
    assert "scheme 3-2-1 (6 locators and 3 clamps" in page and "contacts = 4" not in page
    beaten = table.loc[table["best_p"].idxmax(), "variant"]
    winner = table.loc[table["best_p"].idxmin(), "variant"]
    assert 'id="warm-starts"' in page and "studied again" in page
    assert f"<td>{beaten}</td><td>{winner}</td>" in page
    warm = [r.getMessage() for r in caplog.records if "warm starts" in r.getMessage()]
    assert warm and beaten in warm[0] and "seeded with the best layouts" in warm[0]
