"""The category table on real files: GSO metadata, name words, the keyword table, the list of
"object" fallbacks, and size ranges whose skip message gives the table line that accepts."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
import trimesh
import yaml
from testdata import GSO

from lvs6d.catalogue import build_catalogue
from lvs6d.catalogue.categories import build_category_table, name_words, sizes_m_line, split_compound, widened_range, word_forms
from lvs6d.catalogue.generators import ALL_GENERATORS, GENERATORS
from lvs6d.catalogue.gso import discover_gso
from lvs6d.cli import main
from lvs6d.config import ObjectsConfig

SHOE, HOLDER, USB = "11pro_SL_TRX_FG", "BIA_Cordon_Bleu_White_Porcelain_Utensil_Holder_900028", \
    "Kingston_DT4000MR_G2_Management_Ready_USB_64GB"
# The GSO models issue 21 found filed as "object", with the test meshes standing in for them.
ISSUE_21 = {"Granimals_20_Wooden_ABC_Blocks_Wagon": ("toy_vehicle", "Craftsman_Grip_Screwdriver_Phillips_Cushion"),
            "Room_Essentials_Dish_Drainer_Collapsible_White": ("dish_rack", SHOE),
            "Sterilite_Caddy_Blue_Sky_17_58_x_12_58_x_9_14": ("organizer", HOLDER),
            "Razer_Kraken_Pro_headset_Full_size_Black": ("headphones", SHOE)}


def _copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, copy_function=shutil.copyfile)
    for p in [dst, *dst.rglob("*")]:            # the shared test data is read-only
        p.chmod(0o755 if p.is_dir() else 0o644)
    return dst


def _scaled_obj(model: str, dst: Path, largest_extent: float) -> Path:
    """A copy of a GSO test OBJ scaled so that its largest extent is ``largest_extent`` (file units)."""
    src = GSO / model / "meshes" / "model.obj"
    k = largest_extent / float(trimesh.load(src, force="mesh", process=False).extents.max())
    out = []
    for ln in src.read_text().splitlines():
        if ln.startswith("v "):
            x, y, z = (float(t) * k for t in ln.split()[1:4])
            ln = f"v {x:.7f} {y:.7f} {z:.7f}"
        out.append(ln)
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("\n".join(out) + "\n")
    return dst


def test_the_four_gso_models_of_issue_21_get_their_category(tmp_path, capsys):
    root = tmp_path / "gso"
    for name, (_, stand_in) in ISSUE_21.items():
        _copy_tree(GSO / stand_in, root / name)
        (root / name / "metadata.pbtxt").unlink(missing_ok=True)      # the name alone must tell
    found = discover_gso(root, build_category_table())
    assert {e.key.instance: e.key.category for e in found.entries} == {n: c for n, (c, _) in ISSUE_21.items()}
    assert {e.category_choice.rule for e in found.entries} == {"keyword"}
    _copy_tree(GSO / USB, root / "Zzyzx_Gadget_2000")                  # no rule can name this one
    assert main(["assets", "check", str(root), "--set", f"objects.cache_dir={tmp_path / 'cache'}"]) == 0
    out = capsys.readouterr().out
    objects = [ln for ln in out.splitlines() if ln.startswith("OBJECT: ")]
    assert objects == [f"OBJECT: {root / 'Zzyzx_Gadget_2000' / 'meshes' / 'model.obj'}: Zzyzx_Gadget_2000 is an "
                       "'object': no model, keyword or metadata rule matched (words tried: zzyzx, gadget, 2000; "
                       "no metadata category); name its category with `models: {Zzyzx_Gadget_2000: CATEGORY}` "
                       "in your objects.category_table"]
    assert "5 usable, 0 skipped" in out and "1 of category 'object'" in out


def test_a_gso_model_takes_its_metadata_category_in_the_gso_and_folder_layouts(tmp_path):
    root = tmp_path / "gso"
    _copy_tree(GSO / SHOE, root / "Unnamed_Model_42")         # metadata.pbtxt: categories { first: "Shoe" }
    (choice,) = [e.category_choice for e in discover_gso(root, build_category_table()).entries]
    assert (choice.category, choice.rule, choice.metadata) == ("shoe", "metadata", "Shoe")
    cat = build_catalogue(ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c")))
    assert [(k.category, k.instance) for k in cat.keys()] == [("shoe", "Unnamed_Model_42")]


def test_metadata_name_words_and_keywords_in_their_order():
    t = build_category_table()
    # A specific metadata category beats the name's words (a colour here) ...
    assert t.category_of("ASICS_GELBlur33_20_GS_BlackWhiteSafety_Orange", "Shoe") == "shoe"
    # ... a coarse one comes after them, through the keywords or slugged; "None" is none.
    assert t.category_of("FIRE_TRUCK", "Toys") == "toy_vehicle"
    assert t.category_of("Something", "Toys") == "toy"
    assert t.category_of("Something", "Consumer Goods") == "consumer_goods"
    assert t.classify("Something", "None").rule == "fallback"
    # Plurals, several-word keywords, and keywords placed before the ones they would lose to.
    assert t.category_of("065-a_cups") == "cup"
    assert t.category_of("Wooden_ABC_123_Blocks_50_pack") == "block"
    assert t.category_of("BIA_Porcelain_Ramekin_With_Glazed_Rim_35_45_oz_cup") == "bowl"
    assert t.category_of("Razer_Goliathus_Control_Edition_Small_Soft_Gaming_Mouse_Mat") == "mat"
    assert t.category_of("028_skillet_lid") == "lid"
    assert t.category_of("KS_Chocolate_Cube_Box_Assortment_By_Neuhaus_2010_Ounces") == "box"
    assert t.category_of("Brisk_Iced_Tea_Lemon_12_12_fl_oz_355_ml_cans_144_fl_oz_426_lt") == "box"
    assert t.category_of("013_apple") == "fruit"
    # Every category the bundled table names has a size range: its own or its generator's.
    cats = set(t.models.values()) | set(t.metadata.values()) | {c for _, c in t.keywords + t.products}
    assert cats <= set(t.sizes_m) | set(GENERATORS), cats - set(t.sizes_m) - set(GENERATORS)


# Real object names of four datasets (issue 33): HOPE (Tyree et al., IROS 2022) names its 28
# grocery packages by what is inside, YCB (Calli et al. 2015) and LIBERO (Liu et al., NeurIPS
# 2023) by object and product words, GSO (Downs et al., ICRA 2022) by brand and product. The
# category is what the name alone says: HOPE's Cherries, Peaches and Pineapple are cans, but
# YCB's 015_peach is a fruit and no word tells them apart. With the table before issue 33, 34 of
# these 62 fell back to "object" (chefmate_8_frypan, Ketchup, every HOPE sauce, soup and box)
# and 6 more got another category (pan, orange for OrangeJuice, pot for moka_pot); now none.
REAL_NAMES = {
    # HOPE
    "AlphabetSoup": "can", "BBQSauce": "bottle", "Butter": "box", "Cherries": "fruit",
    "ChocolatePudding": "box", "Cookies": "box", "Corn": "can", "CreamCheese": "box",
    "GranolaBars": "box", "GreenBeans": "can", "Ketchup": "bottle", "MacaroniAndCheese": "box",
    "Mayo": "bottle", "Milk": "box", "Mushrooms": "can", "Mustard": "bottle", "OrangeJuice": "box",
    "Parmesan": "bottle", "Peaches": "fruit", "PeasAndCarrots": "can", "Pineapple": "pineapple",
    "Popcorn": "box", "Raisins": "box", "SaladDressing": "bottle", "Spaghetti": "box",
    "TomatoSauce": "can", "Tuna": "can", "Yogurt": "cup",
    # YCB
    "003_cracker_box": "box", "004_sugar_box": "box", "005_tomato_soup_can": "can",
    "006_mustard_bottle": "bottle", "007_tuna_fish_can": "can", "008_pudding_box": "box",
    "021_bleach_cleanser": "bottle", "024_bowl": "bowl", "025_mug": "mug", "027_skillet": "frying_pan",
    "028_skillet_lid": "lid", "035_power_drill": "power_drill", "037_scissors": "scissors",
    "044_flat_screwdriver": "screwdriver",
    # LIBERO
    "chefmate_8_frypan": "frying_pan", "white_yellow_mug": "mug", "ketchup": "bottle",
    "black_book": "book", "wine_bottle": "bottle", "plate": "plate", "akita_black_bowl": "bowl",
    "moka_pot": "kettle", "bowl_drainer": "dish_rack", "alphabet_soup": "can", "bbq_sauce": "bottle",
    "new_salad_dressing": "bottle", "orange_juice": "box", "cream_cheese": "box",
    "glazed_rim_porcelain_ramekin": "bowl",
    # GSO
    "Calphalon_Kitchen_Essentials_12_Cast_Iron_Fry_Pan_Black": "frying_pan",
    "Chefmate_8_Frypan": "frying_pan", "Nordic_Ware_Original_Bundt_Pan": "baking_dish",
    "Threshold_Porcelain_Teapot_White": "teapot", "Black_Elderberry_Syrup_54_oz_Gaia_Herbs": "bottle",
}


def test_real_dataset_names_get_sensible_categories():
    t = build_category_table()
    got = {name: t.category_of(name) for name in REAL_NAMES}
    assert {n: c for n, c in got.items() if c != REAL_NAMES[n]} == {}
    assert sum(c == "object" for c in got.values()) == 0


def test_names_are_tokenised_singularised_and_split_into_known_words():
    t = build_category_table()
    assert name_words("BBQSauce") == ("bbq", "sauce")
    assert name_words("Cola12_12oz") == ("cola", "12", "12", "oz")
    assert name_words("MacaroniAndCheese") == ("macaroni", "and", "cheese")
    for plural, singular in [("cups", "cup"), ("boxes", "box"), ("cherries", "cherry"), ("knives", "knife"),
                             ("tomatoes", "tomato"), ("glasses", "glass"), ("mice", "mouse")]:
        assert singular in word_forms(plural), plural
    assert word_forms("glass") == ("glass",) and word_forms("bus") == ("bus",)
    vocab = {"fry", "pan", "ketchup", "bottle", "cup", "cake", "glass"}
    assert split_compound("frypan", vocab) == ("fry", "pan")
    assert split_compound("ketchupbottles", vocab) == ("ketchup", "bottles")
    assert split_compound("glassassrt", vocab) is None and split_compound("pan", vocab) is None
    # The compound's last part is its head: a keyword must end there.
    choice = t.classify("chefmate_8_frypan")
    assert (choice.category, choice.matched, choice.words) == ("frying_pan", "fry pan", ("chefmate", "8", "fry+pan"))
    assert t.category_of("Heinz_Ketchupbottle") == "bottle"
    assert t.category_of("Tablespoon_Set") == "spoon"
    assert t.category_of("Buttermilk_Pancake_Mix") == "box"                 # no pan
    assert t.category_of("Little_Debbie_Chocolate_Cupcakes_8_ct") == "object"  # no cup
    assert t.category_of("Scissor") == "scissors"                           # singular of a plural keyword


def test_synonyms_are_one_canonical_class_named_as_the_procedural_catalogue(tmp_path):
    t = build_category_table()
    for name in ("027_skillet", "chefmate_8_frypan", "Frying_Pan_Nonstick", "Cast_Iron_Fry_Pan", "Saute_Pan",
                 "Chefmate_8_Frypan", "Generic_Pan_10_inch"):
        assert t.category_of(name) == "frying_pan", name
    assert t.category_of("Sauce_Pan_2_qt") == t.category_of("Saucepan") == "saucepan"
    assert t.category_of("Wilton_Easy_Layers_Cake_Pan_Set") == "baking_dish"
    assert t.category_of("Dustpan_Set") == "dustpan"
    assert {"frying_pan", "saucepan"} <= set(ALL_GENERATORS)        # `lvs6d catalogue`'s names
    # Whatever rule names a synonym, the category is the canonical one, sizes included.
    table = tmp_path / "table.yaml"
    table.write_text("models: {My_Old_Pan: pan, My_Skillet: skillet}\n")
    user = build_category_table(table)
    assert user.category_of("My_Old_Pan") == user.category_of("My_Skillet") == "frying_pan"
    assert user.size_range_m("pan") == user.size_range_m("frying_pan")
    # The bundled table names canonical categories only.
    named = set(t.models.values()) | set(t.metadata.values()) | {c for _, c in t.keywords + t.products}
    assert not named & set(t.aliases), named & set(t.aliases)
    assert not set(t.aliases.values()) & set(t.aliases)


def test_product_words_come_after_object_words_and_the_metadata_category():
    t = build_category_table()
    assert t.category_of("Heinz_Tomato_Ketchup_20_oz") == "bottle"
    assert t.category_of("Mustard_Yellow_Coffee_Mug") == "mug"                      # a colour here
    assert t.category_of("Sauce_Pan") == "saucepan"
    assert t.category_of("POUNDING_MUSHROOMS", "Toys") == "toy"
    assert t.category_of("Pass_The_Popcorn_Movie_Guessing_Game", "Board Games") == "board_game"
    assert t.category_of("Black_Elderberry_Syrup_54_oz", "Consumer Goods") == "bottle"   # before the slug
    assert t.category_of("Something", "Consumer Goods") == "consumer_goods"
    assert t.classify("Ketchup").rule == "keyword"


def test_ranges_hold_the_real_objects_they_cite():
    t = build_category_table()
    seen = {("bowl", 0.0887), ("bowl", 0.16), ("bowl", 0.285), ("mug", 0.117), ("mug", 0.166), ("plate", 0.258),
            ("cup", 0.055), ("can", 0.085), ("can", 0.25), ("bottle", 0.27), ("box", 0.21), ("knife", 0.215),
            ("fork", 0.198), ("spoon", 0.195), ("pitcher", 0.239), ("lid", 0.27), ("frying_pan", 0.356),
            ("ball", 0.0427), ("ball", 0.22), ("dice", 0.016), ("fruit", 0.045), ("fruit", 0.10), ("banana", 0.19),
            ("orange", 0.073), ("dish_rack", 0.368), ("organizer", 0.448), ("headphones", 0.20),
            ("teapot", 0.187), ("scissors", 0.2096), ("shoe", 0.291), ("screwdriver", 0.2604)}
    for category, size_m in sorted(seen):
        lo, hi = t.size_range_m(category)
        assert lo <= size_m <= hi, (category, size_m, (lo, hi))
    for category, (lo, hi) in t.sizes_m.items():
        assert 0 < lo < hi and (category in ("object", "toy", "block", "toy_vehicle") or hi / lo <= 12), category


def test_an_88_7_mm_ramekin_is_a_bowl(tmp_path):
    root = tmp_path / "flat"
    _scaled_obj(HOLDER, root / "Threshold_Ramekin_White_Porcelain.obj", 0.0887)
    cat = build_catalogue(ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c")))
    (k,) = cat.keys()
    assert (k.category, cat.asset_meta(k)["unit"]) == ("bowl", "m") and not cat.problems()
    assert cat.load(k).size_m.max() == pytest.approx(0.0887, rel=1e-5)


def test_a_size_skip_gives_the_table_line_that_accepts_it(tmp_path):
    root = tmp_path / "meshes"
    _scaled_obj(HOLDER, root / "bowl" / "tiny_dish" / "model.obj", 0.045)     # below bowl's 0.06 m
    cfg = ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c"))
    cat = build_catalogue(cfg)
    assert cat.keys() == []
    (p,) = cat.problems()
    assert p.reason.startswith("absurd size") and "`sizes_m: {bowl: [0.04, 0.4]}`" in p.reason
    assert "as a bowl of 45.0 mm (unit m)" in p.reason
    line = re.search(r"`(sizes_m: [^`]+)`", p.reason).group(1)
    table = tmp_path / "table.yaml"
    table.write_text(line + "\n")
    accepted = build_catalogue(ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c"),
                                             category_table=str(table)))
    (k,) = accepted.keys()
    assert k.category == "bowl" and not accepted.problems()
    assert accepted.load(k).size_m.max() == pytest.approx(0.045, rel=1e-5)


def test_a_size_skip_in_a_fixed_unit_names_the_unit_that_fits(tmp_path):
    root = tmp_path / "gso"
    model = _copy_tree(GSO / "Diamond_Visions_Scissors_Red", root / "Diamond_Visions_Scissors_Red")
    _scaled_obj("Diamond_Visions_Scissors_Red", model / "meshes" / "model.obj", 209.569)     # in mm
    cfg = ObjectsConfig.of(catalogue="gso", gso={"dir": str(root)}, cache_dir=str(tmp_path / "c"))   # gso.unit: m
    (p,) = build_catalogue(cfg).problems()
    assert "or set objects.gso.unit=mm (209.6 mm)" in p.reason and "`sizes_m: {scissors: [0.08, 240]}`" in p.reason
    mm = build_catalogue(ObjectsConfig.of(catalogue="gso", gso={"dir": str(root), "unit": "mm"},
                                          cache_dir=str(tmp_path / "c")))
    assert [k.category for k in mm.keys()] == ["scissors"] and not mm.problems()


def test_a_size_skip_cached_without_the_line_is_made_again(tmp_path):
    root = tmp_path / "meshes"
    _scaled_obj(HOLDER, root / "bowl" / "tiny_dish" / "model.obj", 0.045)
    cfg = ObjectsConfig.of(catalogue="folder", folder={"dir": str(root)}, cache_dir=str(tmp_path / "c"))
    first = build_catalogue(cfg)
    first.keys()
    (meta_path,) = (tmp_path / "c").rglob("meta.json")
    meta = json.loads(meta_path.read_text())
    old = {"status": "bad", "reason": meta["reason"].split("; to use it")[0], "path": meta["path"]}
    meta_path.write_text(json.dumps(old))                # as an earlier version cached it
    again = build_catalogue(cfg)
    (p,) = again.problems()
    assert again.report.prepared == 1 and "`sizes_m: {bowl: [0.04, 0.4]}`" in p.reason


def test_the_suggested_line_reads_back_as_written():
    assert widened_range((0.09, 0.3), 0.0887) == (0.08, 0.3)
    assert widened_range((0.09, 0.3), 0.5) == (0.09, 0.55)
    for category in ("bowl", "no", "1.5", "null"):
        line = sizes_m_line(category, (0.04, 0.4))
        assert yaml.safe_load(line) == {"sizes_m": {category: [0.04, 0.4]}}, line
