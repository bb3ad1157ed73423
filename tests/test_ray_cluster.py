"""`daisy-experiment --ray ADDRESS` on a cluster: a Ray head on this machine, reached at
127.0.0.1, and a second node joining it, each on its own ports and one CPU, started and stopped
by this test alone (Ray's `cluster_utils.Cluster`, no `ray stop`). Ray resolves a loopback
address to the machine's own, so its nodes listen there. Needs the `ray` extra, which README's
test command installs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from .test_experiment import _strip_timing

pytestmark = pytest.mark.slow

ARGS = ["obstacles", "--trials", "2", "--duration", "20"]


def _experiment(*argv: str) -> None:
    cli = Path(sys.executable).parent / "daisy-experiment"
    done = subprocess.run([str(cli), *ARGS, *argv], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]


def test_trials_spread_over_a_two_node_cluster_give_the_pool_s_results(tmp_path):
    from ray.cluster_utils import Cluster

    head = {"num_cpus": 1, "include_dashboard": False}
    cluster = Cluster(
        initialize_head=True, head_node_args=head, shutdown_at_exit=True, enable_token_auth=False
    )
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        address = "127.0.0.1:" + cluster.address.rsplit(":", 1)[1]
        nodes = {n.node_id for n in cluster.list_all_nodes()}
        assert len(nodes) == 2
        _experiment("--out", str(tmp_path / "ray"), "--ray", address)
    finally:
        cluster.shutdown()  # its own processes only
    _experiment("--out", str(tmp_path / "pool"), "--workers", "2")
    on_ray = json.loads((tmp_path / "ray" / "results.json").read_text())
    pooled = json.loads((tmp_path / "pool" / "results.json").read_text())
    ran_on = [t["timing"]["node_id"] for t in on_ray["results"]]
    assert len(ran_on) == 4 and set(ran_on) == nodes  # every trial placed, both nodes used
    assert _strip_timing(on_ray) == _strip_timing(pooled)
