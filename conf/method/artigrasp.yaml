# ArtiGrasp: articulation features on, curriculum as configured.
name: artigrasp
features:
  articulation: true
