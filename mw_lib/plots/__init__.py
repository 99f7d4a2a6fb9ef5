"""Plots: the figures of the notebooks (`common` helpers, `oscillator`, `low_level`, `grf`,
`rhythm`, `report_figures`) and the offscreen state renderer (`render`)."""
