# A selection and the generated node of the constructor's defaults (tkc_defaults/solver/template_trimmed).
defaults:
  - /tkc_defaults/solver/template_trimmed@_here_
  - _self_

name: template_trimmed
