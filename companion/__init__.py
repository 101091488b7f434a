"""The companion: one per aircraft, the only place the distributed formation algorithm runs."""
