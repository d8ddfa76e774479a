# Settings and paths of the fast-model rules (workflow/rules/smith.smk).

SMITH = config["smith"]
DMAP = config["decision_map"]
DMAP_THETAS = [wfcommon.theta_label(t) for t in DMAP["thetas_deg"]]
if int(SMITH["max_photons"]) < int(SMITH["photons"]):
    _config_error("smith.max_photons", f"{SMITH['max_photons']} < smith.photons {SMITH['photons']}")
if int(DMAP["max_photons"]) < int(DMAP["photons"]):
    _config_error("decision_map.max_photons", f"{DMAP['max_photons']} < decision_map.photons {DMAP['photons']}")
if list(DMAP["alphas"]) != sorted(set(DMAP["alphas"])):
    _config_error("decision_map.alphas", f"{DMAP['alphas']} must increase strictly")
if int(ACC["fast_max_photons"]) < int(ACC["fast_photons"]):
    _config_error("accuracy.fast_max_photons", f"{ACC['fast_max_photons']} < accuracy.fast_photons {ACC['fast_photons']}")


def smith_entry_path(scene, theta):
    return f"{OUT}/smith/entries/{scene}/theta{theta}.json"


def decision_slice_path(stack, theta):
    return f"{OUT}/decision_map/slices/{stack}/theta{theta}.json"
