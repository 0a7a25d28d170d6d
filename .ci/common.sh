# shellcheck shell=bash
# Shared by .ci/run and .ci/lock (sourced, not run).

# The packages whose versions each pass prints.
KEY_PACKAGES="numpy numba llvmlite scipy shapely gymnasium pettingzoo pyyaml matplotlib tqdm rich \
torch stable-baselines3 sb3-contrib tensorboard ray pygame pytest hypothesis ruff selenium"

# The README's test command, read from README.md so that CI runs it exactly as written.
readme_test_command() {
    local cmd
    local pattern='^pip install torch==[0-9.]+ && pip install -e "\.\[[a-z,]+\]" && python -m pytest'
    cmd="$(grep -m1 -E "$pattern" README.md)" || {
        echo "README.md has no test command of the form" \
            "'pip install torch==X && pip install -e \".[extras]\" && python -m pytest ...'" >&2
        return 1
    }
    printf '%s\n' "$cmd"
}

# Create a virtual environment at $1 with a current pip, and activate it.
fresh_venv() {
    python3 -m venv "$1" || return 1
    # shellcheck disable=SC1091
    source "$1/bin/activate" || return 1
    python -m pip install --quiet --upgrade pip
}

# Print the installed versions of KEY_PACKAGES (a missing one shows as "-").
show_versions() {
    # shellcheck disable=SC2086 # one argument per package
    python - $KEY_PACKAGES <<'EOF'
import sys
from importlib.metadata import PackageNotFoundError, version

for name in sys.argv[1:]:
    try:
        v = version(name)
    except PackageNotFoundError:
        v = "-"
    print(f"  {name:<18} {v}")
EOF
}

# Fail unless torch is the CPU build 2.13.0 and no CUDA library package came in with it
# (nvidia-ml-py, a small pure-Python NVML binding that Ray's dashboard uses, is not one).
check_cpu_torch() {
    local cuda
    python -c '
import sys, torch
ok = torch.__version__ == "2.13.0+cpu" and torch.version.cuda is None
print(f"  torch {torch.__version__}, cuda {torch.version.cuda}")
sys.exit(0 if ok else 1)
' || {
        echo "torch is not the 2.13.0 CPU build" >&2
        return 1
    }
    cuda="$(python -m pip list --format=freeze 2>/dev/null | grep -i '^nvidia-' | grep -iv '^nvidia-ml-py==')"
    if [ -n "$cuda" ]; then
        echo "CUDA packages were installed:" >&2
        echo "$cuda" >&2
        return 1
    fi
}
