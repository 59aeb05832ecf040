"""Bridges to other simulators; each an optional extra (``hqp.integrations.irsim``: ``[irsim]``)."""
