# Sourced by the training scripts: the fine-tuning config of each shipped model on the reactive
# demonstrations (the SMAE also sees laser noise, the MMAE has its own settings).
reactive_config() { # model name: prints its config file
    case $1 in
    smae) echo weights/config/finetune-reactive-smae.toml ;;
    mmae) echo weights/config/finetune-reactive-mmae.toml ;;
    *) echo weights/config/finetune-reactive.toml ;;
    esac
}
