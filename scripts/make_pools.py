#!/usr/bin/env python3
"""Write data/pools/default.json and data/pools/shared.json: every object mesh of data/ and
../shared/data in exactly one split (training, dev, test), at real size, or skipped with a
reason. The split rule is in BENCHMARKS.md ("The benchmark: dev and test"); run from the repo
root: python3 scripts/make_pools.py (needs ../shared/data for the KIT extents)."""
import hashlib, json, os, re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared", "data", "meshes")
POOLS = os.path.join(ROOT, "data", "pools")

# YCB: metre meshes at true size; masses from the YCB object list (Calli et al. 2015) as used
# by data/scenes/novel.json, +-5 %.
YCB_TRAINING = ["bleach_cleanser", "cracker_box", "master_chef_can", "mustard_bottle",
                "potted_meat_can", "shampoo", "sugar_box", "tomato_soup_can"]
YCB_DEV = {  # name: (mass kg, note)
    "mug": (0.118, "YCB 025 mug"), "pitcher": (0.178, "YCB 019 pitcher base, empty"),
    "power_drill": (0.895, "YCB 035 power drill"), "blue_cup": (0.080, "blue plastic cup, handle"),
}
# ycb-extra: new training objects (SOURCES.md: "more YCB scans for training").
YCB_EXTRA = {"bowl": "textured.obj", "phillips_screwdriver": "textured.obj",
             "large_clamp": "textured.obj", "YcbFoamBrick": "textured_simple_reoriented.obj",
             "YcbGelatinBox": "textured_simple_reoriented.obj"}

# KIT (dex-net): every scan was rescaled so that its middle bounding-box extent is 4.5 cm
# (checked: all 129 have one extent of 4.5 cm). Real size: the longest side, cm, estimated
# from the product (typical retail size of that package type; the four novel.json uses keep
# their sizes), and a category giving the density range (kg/m3 of the convex hull).
KIT = {
 "Amicelli": (17, "box"), "BakingSoda": (9, "box"), "BakingVanilla": (9, "box"),
 "BathDetergent": (22, "liquid"), "BlueSaltCube": (11.5, "box"), "BroccoliSoup": (15, "box"),
 "CatLying": (10, "figure"), "CatSitting": (10, "figure"), "CeylonTea": (13, "box"),
 "ChickenSoup": (15, "box"), "ChocMarshmallows": (18, "box"), "ChocSticks2": (20, "box"),
 "ChocSticks": (20, "box"), "ChocoIcing": (11, "box"), "ChocolateBars": (18, "box"),
 "ChoppedTomatoes": (11, "can"), "Clown": (12, "figure"), "CoffeeBox": (14, "box"),
 "CoffeeCookies": (22, "box"), "CoffeeFilters2": (15, "box"), "CoffeeFilters": (20, "box"),
 "CokePlasticLarge": (33, "liquid"), "CokePlasticSmallGrasp": (20.5, "liquid"),
 "CokePlasticSmall": (20.5, "liquid"), "CondensedMilk": (9, "can"),
 "CoughDropsBerries": (9, "box"), "CoughDropsHoney": (9, "box"), "CoughDropsLemon": (9, "box"),
 "Curry": (11, "jar"), "DanishHam": (12, "can"), "Deodorant": (15, "liquid"),
 "Dog": (10, "figure"), "DropsCherry": (10, "box"), "DropsOrange": (10, "box"),
 "Dwarf": (14, "figure"), "FennelTea": (13, "box"), "Fish": (10, "figure"),
 "FizzyTabletsCalcium": (15, "box"), "FizzyTablets": (15, "box"), "FlowerCup": (10, "vessel"),
 "FruitBars": (15, "box"), "FruitDrink": (12, "liquid"), "FruitTea": (13, "box"),
 "Glassbowl": (14, "vessel"), "GreenCup": (10, "vessel"), "GreenSaltCylinder": (13, "box"),
 "HamburgerSauce": (18, "liquid"), "Heart1": (10, "figure"), "HerbSalt": (10, "jar"),
 "HeringTin": (17, "can"), "HotPot2": (12, "box"), "HotPot": (12, "box"),
 "HygieneSpray": (20, "liquid"), "InstantDumplings": (16, "box"), "InstantIceCoffee": (14, "box"),
 "InstantMousse": (14, "box"), "InstantSauce2": (18, "box"), "InstantSauce": (14, "box"),
 "InstantSoup": (15, "box"), "InstantTomatoSoup": (15, "box"), "JamSugar": (15, "box"),
 "KnaeckebrotRye": (22, "box"), "Knaeckebrot": (22, "box"), "KoalaCandy": (14, "box"),
 "LetterP": (10, "figure"), "LivioClassicOil": (25, "liquid"), "LivioSunflowerOil": (25, "liquid"),
 "Margarine": (16, "box"), "Marjoram": (11, "jar"), "MashedPotatoes": (17, "box"),
 "MelforBottle": (22, "liquid"), "MilkDrinkVanilla": (12, "liquid"), "MilkRice": (17, "box"),
 "Moon": (10, "figure"), "MuesliBars": (12, "box"), "NutCandy": (15, "box"),
 "NutellaGo": (10, "box"), "OrangeMarmelade": (12, "jar"), "OrgFruitTea": (13, "box"),
 "OrgHerbTea": (13, "box"), "Paprika": (11, "jar"), "PatchesSensitive": (10, "box"),
 "Patches": (10, "box"), "Peanuts2": (12, "can"), "Peanuts": (12, "can"), "Peas": (11, "can"),
 "PineappleSlices": (11, "can"), "Pitcher": (15, "vessel"), "Pony": (10, "figure"),
 "PotatoeDumplings": (17, "box"), "PotatoeStarch": (14, "box"), "PotatoeSticks": (18, "box"),
 "PowderedSugarMill": (17, "box"), "PowderedSugar": (15, "box"), "RavioliLarge": (12, "can"),
 "RedCup": (11, "vessel"), "Rice": (20, "box"), "RuskWholemeal": (16, "box"), "Rusk": (18, "box"),
 "SardinesCan": (13, "can"), "SauceThickener": (14, "box"), "SauerkrautSmall": (10, "can"),
 "Sauerkraut": (12, "can"), "Seal": (12, "figure"), "Shampoo": (20, "liquid"),
 "ShowerGel": (20, "liquid"), "SmacksCereals": (30, "box"), "SmallGlass": (10, "vessel"),
 "SoftCakeOrange": (20, "box"), "SoftCheese": (12, "box"), "Sprayflask": (25, "liquid"),
 "Sprudelflasche": (26, "liquid"), "StrawberryPorridge": (18, "box"), "Sweetener": (12, "box"),
 "TomatoHerbSauce": (15, "box"), "TomatoSauce": (15, "box"), "Toothpaste": (19, "box"),
 "Tortoise": (12, "figure"), "ToyCarYelloq": (14, "figure"), "VitalisCereals": (25, "box"),
 "Wafflerolls": (18, "box"), "Waterglass": (12, "vessel"), "WhippedCream2": (20, "liquid"),
 "WhippedCream": (20, "liquid"), "Wineglass": (20, "vessel"), "YellowSaltCube2": (11.5, "box"),
 "YellowSaltCube": (11.5, "box"), "YellowSaltCylinderSmall": (11, "box"),
 "YellowSaltCylinder": (13, "box"),
}
# Sizes the novel.json scenes already use (named in this repository, so tuned on: dev).
NAMED = {"CokePlasticSmall", "Sprudelflasche", "GreenSaltCylinder", "YellowSaltCube"}
DENSITY = {"box": [150, 500], "liquid": [600, 1000], "can": [700, 1100], "jar": [400, 900],
           "figure": [100, 400], "vessel": [60, 250]}
FRICTION = {"vessel": [0.3, 0.6]}
# Scans of one product, or near-twins, share a family: one split for the family.
FAMILY = [("CokePlastic", "CokePlastic"), ("Livio", "LivioOil"), ("CoughDrops", "CoughDrops"),
          ("FizzyTablets", "FizzyTablets"), ("Drops", "Drops"), ("Patches", "Patches"),
          ("Sauerkraut", "Sauerkraut"), ("Rusk", "Rusk"), ("Knaeckebrot", "Knaeckebrot"),
          ("Org", "OrgTea"), ("YellowSaltCube", "YellowSaltCube"), ("PowderedSugar", "PowderedSugar"),
          ("Cat", "Cat"), ("WhippedCream", "WhippedCream"), ("HotPot", "HotPot"),
          ("ChocSticks", "ChocSticks"), ("CoffeeFilters", "CoffeeFilters"),
          ("InstantSauce", "InstantSauce"), ("Peanuts", "Peanuts")]
# Graspable by the SDH: some extent across which it can close (<= 13 cm), not a crumb.
MAX_SMALLEST, MAX_LONGEST, MIN_LONGEST = 0.13, 0.35, 0.05


def family(name):
    for prefix, fam in FAMILY:
        if name.startswith(prefix):
            return fam
    return re.sub(r"\d+$", "", name)


def kit_split(name):
    fam = family(name)
    if any(family(n) == fam for n in NAMED):
        return "dev"
    # The rule: the family's sha256 decides, about 60 % test, 40 % dev.
    return "test" if int(hashlib.sha256(fam.encode()).hexdigest()[0], 16) < 10 else "dev"


def extents(path):
    lo, hi = [1e9] * 3, [-1e9] * 3
    with open(path) as f:
        for l in f:
            if l.startswith("v "):
                v = list(map(float, l.split()[1:4]))
                lo = [min(a, b) for a, b in zip(lo, v)]
                hi = [max(a, b) for a, b in zip(hi, v)]
    return sorted(h - l for h, l in zip(hi, lo))


def ycb(name, mesh, collision, split, mass=None, note=""):
    o = {"name": "ycb_" + name, "mesh": mesh, "scale": 1.0,
         "scale_basis": "YCB scan in metres (true size)", "split": split,
         "friction": [0.4, 0.8], "note": note}
    if collision:
        o["collision"] = collision
    if mass:
        o["mass"] = [round(mass * 0.95, 4), round(mass * 1.05, 4)]
        o["note"] = note + f"; YCB mass {mass * 1000:.0f} g +-5 %"
    else:
        o["density"] = [300, 900]
    return o


def main():
    default = {"version": 1, "note": "Vendored meshes only (runs on a fresh clone). Training: the meshes data/demos.json teaches on. Dev: the four YCB objects of data/scenes/novel.json (tuned on since they were added, so they cannot be test). No test split: every vendorable non-training mesh has been tuned on; the test split needs ../shared (data/pools/shared.json). Made by scripts/make_pools.py.",
               "objects": [], "skipped": []}
    for n in YCB_TRAINING:
        default["objects"].append(ycb(n, f"../meshes/ycb/{n}.obj", None, "training", None, "taught in data/demos.json"))
    for n, (m, note) in YCB_DEV.items():
        default["objects"].append(ycb(n, f"../meshes/ycb-novel/{n}.obj", f"../meshes/ycb-novel/{n}_collision.obj", "dev", m, note))
    shared = {"version": 1, "note": "Every object mesh of ../shared/data in one split, at real size. Paths are relative to this file (the repository is cloned beside shared/). Training objects are listed so that tests can check that no split shares an object; scenes are never drawn from them. Made by scripts/make_pools.py; the split rule is in BENCHMARKS.md.",
              "objects": [], "skipped": []}
    S = "../../../shared/data/meshes"
    for n, (m, note) in YCB_DEV.items():
        shared["objects"].append(ycb(n, f"{S}/ycb-ocrtoc/{n}/textured.obj", f"{S}/ycb-ocrtoc/{n}/collision.obj", "dev", m, note + " (same scan as data/meshes/ycb-novel)"))
    for n in ["bleach_cleanser", "cracker_box", "sugar_box", "shampoo"]:
        shared["objects"].append(ycb(n, f"{S}/ycb-ocrtoc/{n}/textured.obj", f"{S}/ycb-ocrtoc/{n}/collision.obj", "training", None, "taught in data/demos.json (same object as data/meshes/ycb)"))
    for d, n in [("YcbMustardBottle", "mustard_bottle"), ("YcbTomatoSoupCan", "tomato_soup_can"),
                 ("YcbMasterChefCan", "master_chef_can"), ("YcbPottedMeatCan", "potted_meat_can")]:
        shared["objects"].append(ycb(n, f"{S}/ycb-eleramp/{d}/textured_simple_reoriented.obj", f"{S}/ycb-eleramp/{d}/collision_vhacd.obj", "training", None, "taught in data/demos.json"))
    shared["skipped"].append({"mesh": f"{S}/ycb-eleramp/YcbPowerDrill/textured_simple_reoriented.obj", "reason": "the YCB power drill again (dev as ycb_power_drill): one scan per object"})
    for f in sorted(os.listdir(os.path.join(SHARED, "ycb-google16k"))):
        if f.endswith((".obj", ".gltf")):
            shared["skipped"].append({"mesh": f"{S}/ycb-google16k/{f}", "reason": "another scan of a training object (YCB 003-010: data/meshes/ycb, ycb-extra gelatin box), in the original YCB frames"})
    for n, vis in YCB_EXTRA.items():
        col = "collision_vhacd.obj" if vis.startswith("textured_simple") else "collision.obj"
        shared["objects"].append({"name": "ycb_extra_" + n, "mesh": f"{S}/ycb-extra/{n}/{vis}", "collision": f"{S}/ycb-extra/{n}/{col}",
                                  "scale": 1.0, "scale_basis": "YCB scan in metres (true size)", "split": "training",
                                  "density": [300, 900], "friction": [0.4, 0.8],
                                  "note": "new training object (SOURCES.md: for training; rims, handles)"})
    for n, (longest_cm, cat) in sorted(KIT.items()):
        mesh = f"{S}/kit-dexnet/{n}_800_tex.obj"
        e = extents(os.path.join(SHARED, "kit-dexnet", f"{n}_800_tex.obj"))
        scale = longest_cm / 100.0 / e[2]
        real = [x * scale for x in e]
        if real[0] > MAX_SMALLEST or real[2] > MAX_LONGEST or real[2] < MIN_LONGEST:
            shared["skipped"].append({"mesh": mesh, "reason": f"{real[0]*100:.1f} x {real[1]*100:.1f} x {real[2]*100:.1f} cm at real size: no side the SDH closes across (> {MAX_SMALLEST*100:.0f} cm)"})
            continue
        shared["objects"].append({
            "name": "kit_" + n, "mesh": mesh, "scale": round(scale, 5),
            "scale_basis": f"dex-net rescaled the scan to a 4.5 cm middle extent; longest side set to {longest_cm} cm (estimated {cat} size{', as data/scenes/novel.json' if n in NAMED else ''}): {real[0]*100:.1f} x {real[1]*100:.1f} x {real[2]*100:.1f} cm",
            "split": kit_split(n), "density": DENSITY[cat], "friction": FRICTION.get(cat, [0.4, 0.8]),
            "note": f"KIT {n} ({cat}, family {family(n)})"})
    for name, pool in [("default.json", default), ("shared.json", shared)]:
        with open(os.path.join(POOLS, name), "w") as f:
            json.dump(pool, f, indent=1)
            f.write("\n")
    c = {}
    for o in shared["objects"]:
        c[o["split"]] = c.get(o["split"], 0) + 1
    print("shared:", c, "skipped", len(shared["skipped"]))


main()
