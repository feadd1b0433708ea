import numpy as np
import pytest

from memnav.envs import materials as M


def test_bank_has_many_families_for_every_use():
    assert len(M.FAMILIES) >= 30
    for use in ("floor", "wall", "exterior", "ceiling", "furniture"):
        assert len(M.names_for(use)) >= 2 * M.VARIANTS, use
    assert len(M.FAMILIES) * M.VARIANTS >= 300


@pytest.mark.parametrize("family", sorted(M.FAMILIES))
def test_every_family_generates_a_valid_textured_image(family):
    img = M.generate(M.material_name(family, 0))
    assert img.shape == (M.TEX_SIZE, M.TEX_SIZE, 3) and img.dtype == np.uint8
    assert img.std() > 1.0, "a texture should not be one flat colour"
    again = M.generate(M.material_name(family, 0))
    assert np.array_equal(img, again), "generation must be deterministic"
    other = M.generate(M.material_name(family, 1))
    assert not np.array_equal(img, other), "variants must differ"


def test_textures_tile_without_seams():
    # opposite edges of a tileable texture match about as well as neighbouring rows
    for family in ("plaster", "concrete", "carpet", "marble", "tiles_hex", "stone_wall"):
        img = M.generate(M.material_name(family, 2)).astype(float)
        seam = np.abs(img[0] - img[-1]).mean()
        inner = np.abs(img[100] - img[101]).mean()
        assert seam < 4 * inner + 2, family


def test_cache_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("MEMNAV_CACHE", str(tmp_path))
    M.texture.cache_clear()
    name = M.material_name("brick", 5)
    first = M.texture(name)
    assert (M.cache_dir() / f"{name}.png").exists()
    M.texture.cache_clear()
    assert np.array_equal(M.texture(name), first)
    M.texture.cache_clear()


@pytest.mark.parametrize("name, fragment", [("velvet_00", "family 'velvet'"),
                                             ("brick_99", "variant"), ("brick", "family")])
def test_unknown_material_is_named(name, fragment):
    with pytest.raises(ValueError, match=fragment):
        M.parse_material(name)
