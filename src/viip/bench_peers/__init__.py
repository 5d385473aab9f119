"""Benchmark peers that cannot share viip's virtual environment (other pinocchio versions):
PlaCo and TSID, each run in its own venv (``bench/peers/setup.sh``) as a worker process
(``placo_worker.py``, ``tsid_worker.py``, plain scripts that never import viip) driven over
JSON lines by ``client.PeerProcess`` from viip's venv."""
