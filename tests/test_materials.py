"""Metal optical constants (simcore/materials.py): the lookup cache gives the database's values."""

import json

import pytest

from simcore import materials


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty $SIMCORE_CACHE and no lookups kept in memory."""
    monkeypatch.setenv("SIMCORE_CACHE", str(tmp_path))
    for fn in (materials._lookups, materials.metal_index):
        fn.cache_clear()
    yield tmp_path
    for fn in (materials._lookups, materials.metal_index):
        fn.cache_clear()


def test_cached_lookups_are_the_databases_values_exactly(fresh_cache, monkeypatch):
    table = materials._metal_table("copper")
    direct = complex(table.get_refractive_index(540.0), table.get_extinction_coefficient(540.0))
    first = materials.metal_index("copper", 540.0)
    lo_hi = materials.metal_wavelength_range_nm("copper")
    dataset = materials.Material(kind="conductor", metal="copper").dataset()
    assert first == direct
    stored = json.loads(materials._lookup_cache_path("copper").read_text())
    assert stored["index"][repr(540.0)] == [direct.real, direct.imag] and stored["range_nm"] == list(lo_hi)
    # a new process: nothing in memory, and the database must not be asked again
    for fn in (materials._lookups, materials.metal_index):
        fn.cache_clear()

    def no_database(metal):
        raise AssertionError("the database was read although the value is cached")

    monkeypatch.setattr(materials, "_metal_table", no_database)
    assert materials.metal_index("copper", 540.0) == direct
    assert materials.metal_wavelength_range_nm("copper") == lo_hi
    assert materials.Material(kind="conductor", metal="copper").dataset() == dataset
    with pytest.raises(AssertionError, match="database was read"):  # a wavelength not looked up before
        materials.metal_index("copper", 541.0)


def test_an_unreadable_cache_entry_is_looked_up_again(fresh_cache):
    path = materials._lookup_cache_path("gold")
    path.parent.mkdir(parents=True)
    path.write_text("{not json")
    value = materials.metal_index("gold", 600.0)
    table = materials._metal_table("gold")
    assert value == complex(table.get_refractive_index(600.0), table.get_extinction_coefficient(600.0))
    assert repr(600.0) in json.loads(path.read_text())["index"]
