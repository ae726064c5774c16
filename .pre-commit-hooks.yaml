- id: toolkit-validate
  name: toolkit validate
  description: Check rigged assets (skin weights, skeleton, animation, glTF/USD rules) with toolkit validate.
  entry: toolkit validate
  language: python
  files: \.(glb|gltf|usd|usda|usdc|usdz|cr2|crz|obj|bvh)$
  require_serial: false
