"""The bodies of ``two_agents``: both chains and the mount between their bases as one forest of links."""

from __future__ import annotations


def forest(own, own_deg, mount_length, mount_deg, other, other_deg) -> list[dict]:
    """Links of one agent's model: its chain, a mount link to the other's base, the other's chain on it."""
    n = len(own)
    links = [{"name": f"own{j}", "parent": j - 1, "length": own[j], "init_deg": own_deg[j]} for j in range(n)]
    links.append({"name": "mount", "parent": -1, "length": mount_length, "init_deg": mount_deg})
    links += [{"name": f"other{j}", "parent": n + j, "length": other[j], "init_deg": other_deg[j]} for j in range(len(other))]
    return links
