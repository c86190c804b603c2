"""Fails when a dependency in Cargo.lock declares a rust-version newer than the workspace's.

The MSRV build itself needs a second toolchain, which this machine cannot fetch; this check
catches the usual way an MSRV claim goes stale (a dependency update that needs a newer rustc).
"""
import json
import subprocess
import sys


def version(v):
    parts = [int(p) for p in v.split(".")]
    return tuple(parts + [0] * (3 - len(parts)))


meta = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--locked"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
members = set(meta["workspace_members"])
ours = {p["rust_version"] for p in meta["packages"] if p["id"] in members}
if len(ours) != 1 or None in ours:
    sys.exit(f"workspace members disagree on rust-version: {sorted(map(str, ours))}")
msrv = ours.pop()
# Only the packages the build can reach for this platform (the resolve graph).
reached = {n["id"] for n in meta["resolve"]["nodes"]}
newer = sorted(
    f'{p["name"]} {p["version"]} needs rustc {p["rust_version"]}'
    for p in meta["packages"]
    if p["id"] in reached
    and p["id"] not in members
    and p.get("rust_version")
    and version(p["rust_version"]) > version(msrv)
)
if newer:
    sys.exit(f"rust-version = {msrv}, but:\n  " + "\n  ".join(newer))
print(f"rust-version {msrv}: no dependency declares a newer one ({len(reached)} packages)")
