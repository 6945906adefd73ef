"""Reports over a compiled task: the team plan as text (:mod:`tltlc.analysis.plan`) and
``tltlc check`` (:mod:`tltlc.analysis.check`: vacuity, world findings, output formats)."""
