# @package _global_
# The DSI system of the GENEA Challenge 2022 (Saleh, ICMI '22):
#   python -m gesture.train +experiment=genea22 data.root=/path/to/genea2022
# The group defaults of conf/train.yaml are the paper (data/genea22, model/hybrid_seq2seq,
# callbacks/default, trainer/default: 500 epochs), so this experiment only names its runs.
experiment_name: genea22
