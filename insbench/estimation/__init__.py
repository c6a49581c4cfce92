"""Error model and estimation: the linearised error dynamics (``errormodel``), the covariance
analysis (``covariance``), the filters (``filters``), measurement models (``measurements``) and
the fine-alignment filter model (``alignment``)."""
