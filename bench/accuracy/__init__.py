"""Reward accuracy of the t2reward service against simulator ground truth.

After the paper's ablation (Section 4.3, Fig. 6, Tables 1-2): recorded trajectories of
the tabletop scenes (``dataset``, made by ``python -m bench.accuracy.generate``), noise a
tracker and a VLM bring (``noise``), the methods compared (``methods``), run through the
real server (``tools.server_process``), scored (``scoring``) and reported (``report``).
``python -m bench.accuracy`` runs it all.
"""
