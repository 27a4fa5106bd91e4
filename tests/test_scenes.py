"""Scene catalogue: the paper's experiments as data, and clear errors on bad scene files."""

import pytest

from colontwin import scenes


def test_catalogue_matches_paper_values():
    cat = scenes.catalogue()
    assert {"healthy_3d", "stiff_patch", "soft_patch", "conductivity", "contractility", "non_cellularized",
            "combined"} <= set(cat)
    mu = scenes.load("healthy_3d").mechanics.mu
    assert scenes.load("healthy_3d").patch.patch_enabled is False
    assert scenes.load("stiff_patch").patch.mu_patch == pytest.approx(2 * mu)
    assert scenes.load("soft_patch").patch.mu_patch == pytest.approx(mu / 2)
    assert scenes.load("stiff_patch_r2").geometry["r_max"] == 2.0
    assert scenes.load("conductivity").ep.D_patch_factor == pytest.approx(0.1)
    c = scenes.load("combined")
    assert (c.ep.D_patch_factor, c.ep.reaction_patch_factor, c.patch.alpha_patch_factor) == (0.01, 1e-3, 0.5)
    # the appendix studies: each scene's run.mode names its study, and the study says which solver it runs
    for name, kind in (("conduction_velocity", "ep"), ("calibration_uniaxial", "mechanics"),
                       ("calibration_inflation", "mechanics")):
        s = scenes.load(name)
        assert name in cat and s.run.mode == name and s.study.kind == kind
    assert scenes.load("conduction_velocity").run.t_end == 800.0  # Appendix A: 800 s from rest


def test_overrides_and_errors(tmp_path):
    s = scenes.load("healthy_3d", overrides={"run": {"t_end": 5.0}})
    assert s.run.t_end == 5.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[patch]\nmu_patch = -1.0\n")
    with pytest.raises(ValueError, match="mu_patch"):
        scenes.load(bad)
    bad.write_text("[ep]\nD_sss = 1.0\n")
    with pytest.raises(ValueError, match="D_sss"):
        scenes.load(bad)
    bad.write_text("[meshes]\nx = 1\n")
    with pytest.raises(ValueError, match="meshes"):
        scenes.load(bad)
    bad.write_text("[geometry]\nr_maks = 1\n")
    with pytest.raises(ValueError, match="r_maks"):
        scenes.load(bad)
    bad.write_text("[run]\nH = 0\n")
    with pytest.raises(ValueError, match="'H'"):
        scenes.load(bad)
    with pytest.raises(ValueError, match="no scene"):
        scenes.load("no_such_scene")


def test_file_errors_name_file_section_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("t_end = 5\n")
    with pytest.raises(scenes.SceneError, match=r"key 't_end' is not inside a section; put it under \[run\]"):
        scenes.load(bad)
    bad.write_text("[ep]\nD_s = 1.0\nD_sss = 1.0\n")
    with pytest.raises(scenes.SceneError, match=rf"^{bad}: unknown key 'D_sss' in \[ep\] \(did you mean 'D_s'\?\)"):
        scenes.load(bad)
    bad.write_text("[mechanics]\np0 = \"0.5\"\n")  # a number written as a string
    with pytest.raises(scenes.SceneError, match="'p0' must be a number"):
        scenes.load(bad)
    bad.write_text("[mechanics\n")
    with pytest.raises(scenes.SceneError, match="not valid TOML"):
        scenes.load(bad)
    # an override says where it came from, with the same message after that
    with pytest.raises(scenes.SceneError, match=r"^--set ep.D_sss=1: unknown key 'D_sss' in \[ep\]"):
        scenes.load("healthy_3d", [scenes.parse_set("ep.D_sss=1")])
    with pytest.raises(scenes.SceneError, match=r"^override ep.D_sss: unknown key 'D_sss' in \[ep\]"):
        scenes.load("healthy_3d", {"ep": {"D_sss": 1}})


def test_parse_set_reads_toml_scalars():
    assert [scenes.parse_set(t).value for t in ("ep.dt=0.05", "ep.mass_lumping=true", "run.max_halvings=3",
                                                  "mechanics.activation=literal", 'mechanics.activation="literal"',
                                                  "mechanics.p0 = -1e-3")] == [0.05, True, 3, "literal", "literal",
                                                                              -1e-3]
    o = scenes.parse_set("  patch . mu_patch = 5 ")
    assert (o.section, o.key, o.value, o.where) == ("patch", "mu_patch", 5, "--set   patch . mu_patch = 5 ")
    for bad in ("ep.dt", "dt=0.1", ".dt=0.1", "ep.=0.1"):
        with pytest.raises(scenes.SceneError, match="SECTION.KEY=VALUE"):
            scenes.parse_set(bad)


def test_sections_follow_the_parameter_groups(monkeypatch, tmp_path):
    from colontwin import parameters
    from colontwin.parameters import Param

    assert list(scenes.sections()) == ["geometry", *parameters.GROUPS, "run", *scenes.STUDIES]
    monkeypatch.setitem(parameters.GROUPS, "lumen", {"p_lumen": Param("p_lumen", 0.0, "kPa", "luminal pressure")})
    f = tmp_path / "lumen.toml"
    f.write_text("[lumen]\np_lumen = 2.0\n[patch]\nmu_patch = 5.0\n")
    s = scenes.load(f)
    assert s.section("lumen").p_lumen == s.lumen.p_lumen == 2.0
    assert s.patch.mu_patch == 5.0 and s.mechanics_params()["mu_patch"] == 5.0
    assert s.section("geometry").r_max == 3.0 and s.geometry == {}
    with pytest.raises(KeyError, match="no section"):
        s.section("lumn")
    with pytest.raises(AttributeError):
        _ = s.lumn


def test_geometry_defaults_are_the_patch_spec_defaults():
    import dataclasses

    from colontwin.geometry import PatchSpec

    assert {f.name: f.default for f in dataclasses.fields(PatchSpec)} == {k: p.default
                                                                         for k, p in scenes.GEOMETRY.items()}
    assert scenes.load("stiff_patch_r2").patch_spec() == PatchSpec(r_max=2.0)


def test_validate_run_against_the_ep_step():
    with pytest.raises(scenes.SceneError, match=r"run.H = 0.25 s \(override run.H\) is not a multiple of ep.dt"):
        scenes.load("healthy_3d", {"run": {"H": 0.25}})
    with pytest.raises(scenes.SceneError, match="is not a multiple"):
        scenes.load("healthy_3d", {"ep": {"dt": 0.3}})  # the dt side, with the default H = 0.4
    with pytest.raises(scenes.SceneError, match="shorter than one communication step"):
        scenes.load("healthy_3d", {"run": {"t_end": 0.3}})
    assert scenes.load("healthy_3d", {"run": {"H": 0.3, "t_end": 0.3, "max_halvings": 0}}).run.H == 0.3
    assert scenes.load("healthy_3d", {"run": {"H": 0.7, "t_end": 7.0}, "ep": {"dt": 0.1}}).validate_run() == [
        "scene healthy_3d: H / 2**max_halvings = 0.7 / 2**2 = 0.175 s is not a multiple of ep.dt = 0.1 s, so a step "
        "halved more than 0 time(s) is not a whole number of EP steps (set run.max_halvings = 0, or make H a "
        "multiple of 2**max_halvings * dt = 0.4 s)"]
    w = scenes.load("healthy_3d", {"run": {"t_end": 1.0}}).validate_run()
    assert len(w) == 1 and "not a whole number of communication steps" in w[0]
    # floating point: 0.3 / 0.1 = 2.9999999999999996 is a multiple
    assert scenes.load("healthy_3d", {"run": {"H": 0.3, "max_halvings": 0, "t_end": 0.9}}).validate_run() == []


def test_healthy_is_the_section_and_healthy_3d_the_same_tube_in_3d():
    """The catalogue's healthy scene runs the front's default configuration; healthy_3d differs from it in the
    mechanics model and the EP mesh only (the same physics: every other key equal)."""
    def run_preset(scene, preset):
        return scenes.resolve_plan(scene, preset).preset

    def ep_preset(scene, preset):
        return scenes.resolve_plan(scene, preset).ep_preset

    h, h3 = scenes.load("healthy"), scenes.load("healthy_3d")
    assert (h.mechanics.model, h.ep.mesh_preset, h.run.H, h.ep.dt) == ("axisymmetric", "axial", 0.05, 0.025)
    assert (h3.mechanics.model, h3.ep.mesh_preset, h3.run.H) == ("full", "same", 0.4)
    assert h.validate_run() == []  # H = 2 dt with max_halvings = 0: no warning
    for name in ("ep", "mechanics", "patch", "lumen", "run"):
        a, b = h.section(name).as_dict(), h3.section(name).as_dict()
        differ = {k for k in a if a[k] != b[k]}
        assert differ <= {"model", "solver", "mesh_preset", "dt", "H", "max_halvings", "time_scheme", "n_profile"}, (name, differ)
    assert h.geometry == h3.geometry
    for preset in ("quick", "default", "fine"):  # the axial EP: the 3-D mesh is --preset's (it carries the fields)
        assert run_preset(h, preset) == preset and ep_preset(h, preset) == "axial"
        assert run_preset(h3, preset) == preset
    fine = scenes.load("healthy", {"ep": {"mesh_preset": "fine"}})  # a 3-D EP mesh: the section's 3-D mesh is it
    assert run_preset(fine, "quick") == "fine" and ep_preset(fine, "fine") is None
    assert run_preset(scenes.load("healthy", {"ep": {"mesh_preset": "same"}}), "quick") == "quick"


def test_fmus_of_healthy_carry_the_eps_mesh(monkeypatch):
    """build_fmus.py / ensure_fmus for the healthy scene bake --preset's mesh (the axial EP needs none), as
    `colontwin run` runs it; with a 3-D EP mesh the section's FMUs carry the EP's (fine) and no second one."""
    import colontwin.geometry
    from colontwin.twin.specs import colon_specs

    asked = []

    class Built(Exception):
        pass

    def build_preset(name, patch=None):
        asked.append(name)
        raise Built

    monkeypatch.setattr(colontwin.geometry, "build_preset", build_preset)
    def specs(preset, *scene):
        scene = scenes.load(*scene)
        return colon_specs("fmus", scenes.resolve_plan(scene, preset), scene)

    for preset in ("quick", "default"):
        with pytest.raises(Built):
            specs(preset, "healthy")
    with pytest.raises(Built):
        specs("quick", "healthy", {"ep": {"mesh_preset": "fine"}})
    with pytest.raises(Built):
        specs("quick", "healthy_3d")
    assert asked == ["quick", "default", "fine", "quick"]

