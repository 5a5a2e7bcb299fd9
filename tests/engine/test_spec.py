"""Case specs: defaults, derived values, validation messages, overrides, canonical form, presets."""

import json
from pathlib import Path

import pytest

from engine import presets
from engine import spec as sp
from engine.validation import validate


def test_defaults_are_table_1() -> None:
    s = sp.CaseSpec()
    assert s.particles.youngs_modulus_pa == 1e9
    assert s.particles.poisson_ratio == 0.3
    assert s.particles.density_kg_m3 == 900
    assert s.particles.friction == 0.3 and s.cone.friction == 0.3
    assert s.particles.restitution == 0.01 and s.cone.restitution == 0.01
    assert s.water.density_kg_m3 == 1010 and s.water.viscosity_pa_s == 0.00188
    assert s.motion.cone_speed_m_s == 0.5
    assert s.cone.waterline_diameter_m == 14 and s.cone.depth_below_m == 4
    assert s.numerics.dt_s == "auto"


def test_derived_values_follow_the_formulas() -> None:
    der = sp.derive(presets.preset("T63"))
    assert der.diameter_m == pytest.approx(1 / (1 + 2 * (2 / 3) ** 0.5))
    assert der.bond_radius_m == pytest.approx(der.diameter_m / 2)
    assert der.kn_pa_m == pytest.approx(1e9 / der.diameter_m)  # 2.63e9, not Table 2's 2.63e4
    assert der.kt_pa_m == der.kn_pa_m
    assert der.tau_max_pa == 1e5
    assert der.dt_s == 1e-5 and der.steps == 5_000_000


@pytest.mark.parametrize("name", presets.preset_names())
def test_every_preset_is_valid(name: str) -> None:
    s = presets.preset(name)
    errors = [i for i in validate(s) if i.severity == "error"]
    assert errors == []
    if presets.kind(name) == "reference":
        assert s.numerics.dt_s == 1e-5  # the reference's protocol
    else:
        assert s.numerics.dt_s == "auto" and s.numerics.break_test == "midstep"  # the defaults


def test_field_cases_are_calibrated_and_reach_their_travel() -> None:
    from engine import field_cases as fc

    assert len(fc.MATRIX) == 18 and set(presets.field_names()).isdisjoint(presets.reference_names())
    assert set(fc.MATRIX) | set(fc.VARIANTS) == set(presets.field_names())
    s = presets.preset("cb075-f07-v01")  # names are case-insensitive, like the reference's
    assert s.name == "CB075-F07-V01" and s.preset == "CB075-F07-V01"
    assert (s.sheet.thickness_m, s.sheet.layers, s.motion.cone_speed_m_s) == (0.75, 1, 0.1)
    # sigma_max from the calibration's ratio, the flexural strength for ISO 19906 / Ralston
    assert s.analysis.flexural_strength_pa == 7e5
    assert s.bonds.sigma_max_pa == pytest.approx(7e5 / fc.SIGMA_F_PER_SIGMA_MAX, abs=50)
    # the cone travels TRAVEL_M into the sheet after the approach
    assert s.numerics.duration_s * s.motion.cone_speed_m_s == pytest.approx(fc.TRAVEL_M + 0.1 * fc.APPROACH_S)
    assert s.cone.slope_deg == 52 and s.cone.upper_slope_deg == 78 and s.cone.waterline_diameter_m == 14
    assert "field case" in presets.describe(s.name) and presets.note(s.name).startswith("field:")
    # a spec naming a field preset is accepted; a name that is neither is refused with the known ones
    assert sp.CaseSpec.model_validate({"preset": "CB100-F05-V05"}).preset == "CB100-F05-V05"
    with pytest.raises(ValueError, match="unknown preset 'CB100-F09-V05'.*field cases"):
        sp.CaseSpec.model_validate({"preset": "CB100-F09-V05"})


def test_field_variants_change_one_thing_each() -> None:
    from engine import field_cases as fc

    base = presets.preset("CB100-F05-V10")
    slope = presets.preset("CB100-F05-V10-S30")
    longer = presets.preset("CB100-F05-V10-L60")
    assert fc.FIELD_CASES["CB100-F05-V10-S30"].base == "CB100-F05-V10"
    # a single 30 deg face (the reference's 30 deg cone), everything else the 1 m case's
    assert (slope.cone.slope_deg, slope.cone.upper_slope_deg) == (30.0, None)
    assert slope.model_dump(exclude={"name", "preset", "cone"}) == base.model_dump(
        exclude={"name", "preset", "cone"}
    )
    # a 60 m sheet: 35 m of travel and the same 25 m of intact ice to the far wall at the end
    assert longer.sheet.length_m == 60.0 and longer.cone == base.cone
    travel = (longer.numerics.duration_s - fc.APPROACH_S) * longer.motion.cone_speed_m_s
    assert travel == pytest.approx(35.0) and longer.sheet.length_m - travel == pytest.approx(fc.INTACT_M)
    assert "30 deg cone" in presets.describe("CB100-F05-V10-S30")


def test_presets_match_table_2() -> None:
    t61, t63, t66 = presets.preset("T61"), presets.preset("T63"), presets.preset("T66")
    assert (t61.sheet.length_m, t61.sheet.width_m, t61.sheet.layers, t61.bonds.sigma_max_pa) == (
        100,
        50,
        1,
        9e4,
    )
    assert (t63.sheet.length_m, t63.sheet.width_m, t63.sheet.layers, t63.numerics.duration_s) == (
        50,
        40,
        3,
        50,
    )
    assert t66.cone.slope_deg == 30 and t66.sheet.thickness_m == 0.5 and t66.bonds.enabled
    assert not presets.preset("T52").bonds.enabled
    assert presets.preset("T40").bonds.sigma_max_pa == 8e4 and presets.preset("T47").bonds.sigma_max_pa == 1e5
    with pytest.raises(KeyError, match="unknown preset"):
        presets.preset("T99")


def test_field_errors_name_the_field_and_the_limit() -> None:
    with pytest.raises(sp.SpecError) as exc:
        sp.parse_spec({"sheet": {"layers": 0, "length_m": -5}, "particles": {"poisson_ratio": 0.7}})
    fields = {i.field for i in exc.value.issues}
    assert {"sheet.layers", "sheet.length_m", "particles.poisson_ratio"} <= fields
    text = str(exc.value)
    assert "greater than or equal to 1" in text and "less than 0.5" in text


def test_bonded_contacts_are_native_or_liggghts() -> None:
    assert sp.parse_spec({}).numerics.bonded_contacts == "native"
    spec = sp.parse_spec({"numerics": {"bonded_contacts": "liggghts"}})
    assert spec.numerics.bonded_contacts == "liggghts"
    with pytest.raises(sp.SpecError) as exc:
        sp.parse_spec({"numerics": {"bonded_contacts": "none"}})
    assert [i.field for i in exc.value.issues] == ["numerics.bonded_contacts"]
    assert "'native' or 'liggghts'" in str(exc.value)


def test_bond_precision_is_double_or_mixed() -> None:
    assert sp.parse_spec({}).numerics.bond_precision == "double"
    assert sp.parse_spec({"numerics": {"bond_precision": "mixed"}}).numerics.bond_precision == "mixed"
    with pytest.raises(sp.SpecError) as exc:
        sp.parse_spec({"numerics": {"bond_precision": "half"}})
    assert [i.field for i in exc.value.issues] == ["numerics.bond_precision"]
    assert "'double' or 'mixed'" in str(exc.value)


def test_unknown_fields_are_rejected() -> None:
    with pytest.raises(sp.SpecError, match="sheet.colour"):
        sp.parse_spec({"sheet": {"colour": "white"}})


def test_cross_field_errors_and_warnings() -> None:
    narrow = sp.parse_spec({"sheet": {"width_m": 15}})
    issues = validate(narrow)
    assert any(i.field == "sheet.width_m" and i.severity == "error" for i in issues)
    long_run = sp.parse_spec({"sheet": {"length_m": 20}, "numerics": {"duration_s": 100}})
    warn = [i for i in validate(long_run) if i.severity == "warning"]
    assert any(i.field == "numerics.duration_s" for i in warn)
    big_dt = sp.parse_spec({"numerics": {"dt_s": 0.01}})
    assert any(i.field == "numerics.dt_s" and i.severity == "warning" for i in validate(big_dt))


def test_overrides_by_dotted_path() -> None:
    s = sp.apply_overrides(
        presets.preset("T61"), ["sheet.length_m=20", "bonds.enabled=false", "numerics.dt_s=auto"]
    )
    assert s.sheet.length_m == 20 and not s.bonds.enabled and s.numerics.dt_s == "auto"
    with pytest.raises(sp.SpecError, match="no such field"):
        sp.apply_overrides(s, ["sheet.lenght_m=20"])
    with pytest.raises(sp.SpecError, match="sheet.length_m"):
        sp.apply_overrides(s, ["sheet.length_m=-1"])


def test_canonical_json_and_hash_are_stable() -> None:
    a = presets.preset("T61")
    b = sp.parse_spec(json.loads(sp.canonical_json(a)) | {"name": "renamed"})
    assert sp.canonical_json(a) == sp.canonical_json(b)
    assert sp.spec_hash(a) == sp.spec_hash(b)
    c = sp.apply_overrides(a, ["bonds.sigma_max_pa=80000"])
    assert sp.spec_hash(c) != sp.spec_hash(a)


def test_yaml_and_json_files(tmp_path: Path) -> None:
    (tmp_path / "c.yaml").write_text("name: y\nsheet: {length_m: 30}\n")
    assert sp.load_spec(tmp_path / "c.yaml").sheet.length_m == 30
    (tmp_path / "c.json").write_text(json.dumps({"name": "j", "cone": {"facets": 64}}))
    assert sp.load_spec(tmp_path / "c.json").cone.facets == 64
    (tmp_path / "bad.yaml").write_text("- a list\n")
    with pytest.raises(sp.SpecError, match="mapping"):
        sp.load_spec(tmp_path / "bad.yaml")


def test_names_cannot_smuggle_deck_syntax() -> None:
    for bad in ("x\nshell rm", "a#b", "$(x)", "a&b"):
        with pytest.raises(sp.SpecError, match="name"):
            sp.parse_spec({"name": bad})


def test_json_schema_has_units_in_descriptions() -> None:
    schema = sp.json_schema()
    sheet = schema["$defs"]["Sheet"]["properties"]
    assert "m" in sheet["length_m"]["description"]


def test_ranks_auto_follows_the_particle_count_and_the_cores() -> None:
    spec = sp.CaseSpec()
    assert spec.numerics.ranks == "auto"
    assert sp.ranks_for(spec, 149, cores=2) == 1
    assert sp.ranks_for(spec, 5729, cores=2) == 2
    assert sp.ranks_for(spec, 48048, cores=2) == 2
    assert sp.ranks_for(spec, 48048, cores=64) == 48048 // sp.PARTICLES_PER_RANK
    fixed = sp.apply_overrides(spec, ["numerics.ranks=3"])
    assert sp.ranks_for(fixed, 149, cores=2) == 3
    with pytest.raises(sp.SpecError, match="numerics.ranks"):
        sp.apply_overrides(spec, ["numerics.ranks=0"])
