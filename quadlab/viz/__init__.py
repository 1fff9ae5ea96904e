"""Pictures: the paper's figures (:mod:`.plotting`) and the notebooks' display
helpers and HTML export (:mod:`.notebook`).  Importing this package loads no
matplotlib; its modules do."""
