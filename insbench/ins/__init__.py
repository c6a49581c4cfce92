"""The INS: the strapdown mechanization (``strapdown``), the batch pipeline that corrupts and
integrates (``pipeline``) and the coarse alignment (``coarse``)."""
