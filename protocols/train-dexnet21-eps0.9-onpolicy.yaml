# Dex-Net 2.1 eps = 0.9 refined on its own rollouts (not the paper's; an option, one DAgger step):
# start from the shipped models/dexnet-2.1-eps0.9 (conv layers frozen, as every 2.1 model) and
# fine-tune fc3, pc1, fc4 and fc5 on protocols/dataset-dexnet21-onpolicy.yaml's data, the policy's
# own actions and image candidates on the states it visits, labelled by the quasi-static model.
# Writes results/experimental-models/onpolicy/dexnet-2.1-eps0.9-onpolicy.json + .safetensors; plan
# with it as {name: gqcnn, params: {model: results/experimental-models/onpolicy/dexnet-2.1-eps0.9-onpolicy.json}}.
#   benchbin run protocols/train-dexnet21-eps0.9-onpolicy.yaml --out results/train-dexnet21-eps0.9-onpolicy
include: train-dexnet21-base.yaml
name: train-dexnet21-eps0.9-onpolicy
train:
  model_name: dexnet-2.1-eps0.9-onpolicy
  out_dir: ../results/experimental-models/onpolicy
  init: ../models/dexnet-2.1-eps0.9.json
  dataset:
    path: ../results/dexnet21-onpolicy
    protocol: dataset-dexnet21-onpolicy.yaml
    set: []
  config: {epochs: 5}
