"""The paper's laws, one concept per module, each with its equations:

* :mod:`.vertical`  VIIP vertical law and its impedance designs, Eq. (7)-(15)
* :mod:`.zmp`       ZMP manipulation and the external-force manipulator, Eq. (16)-(19)
* :mod:`.srv`       the strict referential velocity of the COG, the input of Eq. (20)
* :mod:`.support`   support polygon geometry (where the ZMP may go)
* :mod:`.mviip`     MVIIP per-leg impedance, designs and the step phase machine, Eq. (25)-(34)
* :mod:`.checks`, :mod:`.constants`: parameter validation and the shared constants
"""
