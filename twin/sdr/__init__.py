"""SDR samples: the tag pulse detector (``detector``), IQ synthesis from the twin
(``synth``, ``scene``, ``record``), SigMF recordings (``sigmf_io``), IQ sources
(``source``, ``rtlsdr``) and the SDR receiver device (``device``). See README, "SDR
receivers"."""
