# The band-passed contact magnitude as the registration field (keypoints described by dense RootSIFT).
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.contact.ContactDescriptor).
defaults:
  - /tkc_defaults/descriptor/contact@_here_   # every option with its Python default
  - _self_

name: contact
