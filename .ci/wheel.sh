# shellcheck shell=bash
# The wheel pass of .ci/run (sourced, not run): the wheel built from the checkout, installed with
# its base dependencies only into the active (fresh) environment, and the guideinit command run
# from a folder outside the checkout. Needs $work (the run's scratch folder).

# Fail (return 1) with a message on stderr.
wheel_fail() {
    echo "wheel pass: $*" >&2
    return 1
}

pass_wheel() {
    local dist="$work/dist" outside="$work/outside" refused rc
    echo "+ pip wheel --no-deps -w $dist ."
    pip wheel --quiet --no-deps -w "$dist" . || return 1
    echo "+ pip install $(basename "$dist"/guideinit-*.whl)"
    pip install --quiet "$dist"/guideinit-*.whl || return 1
    mkdir -p "$outside" && cd "$outside" || return 1
    python -c '
import agents, baselines, guide_env, harness
for module in (agents, baselines, guide_env, harness):
    assert "site-packages" in module.__file__, f"{module.__name__} from {module.__file__}"
print("  the packages come from the installed wheel")
' || return 1

    echo "+ guideinit evaluate --policy now vt --domain II --inflow 0.05 --seeds 3 --out ev"
    guideinit evaluate --policy now vt --domain II --inflow 0.05 --seeds 3 --out ev || return 1
    for f in config.json episodes.jsonl summary.md summary.json summary.csv; do
        [ -s "ev/$f" ] || wheel_fail "guideinit evaluate wrote no ev/$f" || return 1
    done
    [ "$(wc -l <ev/episodes.jsonl)" -eq 6 ] || wheel_fail "ev/episodes.jsonl: not 6 episodes" ||
        return 1
    compgen -G "ev/*.png" >/dev/null || wheel_fail "guideinit evaluate wrote no plot" || return 1

    echo "+ guideinit replay --policy vt --domain II --seed 0 --duration 200 --out ep.html"
    guideinit replay --policy vt --domain II --seed 0 --duration 200 --out ep.html || return 1
    grep -q "const D = {" ep.html || wheel_fail "ep.html holds no episode" || return 1

    echo "+ guideinit train --out run  (the rl extra is not installed: a clear refusal)"
    refused="$(guideinit train --out run 2>&1)"
    rc=$?
    echo "$refused"
    { [ "$rc" -eq 2 ] && grep -qF "guideinit[rl]" <<<"$refused"; } ||
        wheel_fail "guideinit train without the rl extra: exit $rc, not a clear refusal" || return 1
    echo "wheel pass: the installed command ran from $outside"
}
