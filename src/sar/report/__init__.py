"""Figures, statistics over seeds and the HTML report made from results folders (``sar report``)."""
