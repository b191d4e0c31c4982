"""RCFLane in other libraries' pipelines: `rainaug.integrations.albumentations`.

Each adapter needs its library (``pip install kpndepth[albumentations]``); importing this
package needs none.
"""
